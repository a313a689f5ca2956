// The GIL let go for a stretch of pure C++ (no Python object touched), taken back on leaving
// the scope, an exception included: a service's Zenoh callbacks (Python) then run while the
// mission loop or the collision check computes, instead of waiting for the switch interval.
#pragma once

#include <Python.h>

struct NoGil {
  PyThreadState* state;
  NoGil() : state(PyEval_SaveThread()) {}
  ~NoGil() { PyEval_RestoreThread(state); }
  NoGil(const NoGil&) = delete;
  NoGil& operator=(const NoGil&) = delete;
};
