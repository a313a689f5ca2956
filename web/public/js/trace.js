// A mission's time series as the plots draw them, from the recording (GET .../series) and then
// from live states (SSE), in the units engineers read: joints and drift in degrees, errors and
// clearance in millimetres. The drift is measured from the base's initial pose in the spec
// (where every mission starts), so a page opened mid-flight draws the same curve.
import { DEG, angleBetween, orientationMatrix, matrixToQuaternion, relativeRpy } from "./rotation.js";

// Versions from one counter for every Trace: a page that swaps its trace for a fresh one (the
// whole recording after the live states) never meets the version it last drew by chance.
let versions = 0;
const nextVersion = () => ++versions;

export class Trace {
  constructor(spec, dof) {
    const base = spec?.initial?.base || { position: [0, 0, 0] };
    this.p0 = base.position || [0, 0, 0];
    this.q0 = matrixToQuaternion(orientationMatrix(base));
    this.dof = dof;
    this.t = [];
    this.joints = Array.from({ length: dof }, () => []);
    this.drift = []; // deg, total angle since the start
    this.roll = [];
    this.pitch = [];
    this.yaw = [];
    this.moved = []; // mm, base translation since the start
    this.errPos = []; // mm
    this.errRot = []; // deg
    this.torques = Array.from({ length: dof }, () => []); // N m (null where a state has none)
    this.hasTorques = false;
    this.ct = [];
    this.clearance = []; // mm
    this.version = nextVersion(); // new on every change: the plots redraw only then
  }

  get last() {
    return this.t.length ? this.t[this.t.length - 1] : -Infinity;
  }

  addState(t, position, quaternion, q, errPos, errRot, tau) {
    if (t <= this.last) return; // thinned live states may repeat what the recording gave
    this.t.push(t);
    for (let i = 0; i < this.dof; i++) this.joints[i].push(q[i] * DEG);
    this.drift.push(angleBetween(this.q0, quaternion) * DEG);
    const [r, p, y] = relativeRpy(this.q0, quaternion);
    this.roll.push(r * DEG);
    this.pitch.push(p * DEG);
    this.yaw.push(y * DEG);
    this.moved.push(Math.hypot(position[0] - this.p0[0], position[1] - this.p0[1], position[2] - this.p0[2]) * 1000);
    this.errPos.push(errPos * 1000);
    this.errRot.push(errRot * DEG);
    for (let i = 0; i < this.dof; i++) this.torques[i].push(tau?.length ? tau[i] : null);
    if (tau?.length) this.hasTorques = true;
    this.version = nextVersion();
  }

  addClearance(t, distance) {
    if (this.ct.length && t <= this.ct[this.ct.length - 1]) return;
    this.ct.push(t);
    this.clearance.push(distance * 1000);
    this.version = nextVersion();
  }

  // The series endpoint's columns.
  addSeries(series) {
    const s = series.states;
    for (let i = 0; i < s.t.length; i++) {
      this.addState(s.t[i], s.base_position[i], s.base_quaternion[i], s.q[i], s.err_pos[i], s.err_rot[i], s.tau?.[i]);
    }
    const c = series.clearance;
    for (let i = 0; i < c.t.length; i++) this.addClearance(c.t[i], c.min_distance[i]);
  }

  // A RobotState from the event stream.
  addRobotState(state) {
    this.addState(state.t, state.base.position, state.base.quaternion, state.q, state.err_pos, state.err_rot, state.tau);
  }
}
