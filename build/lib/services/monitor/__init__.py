"""The mission monitor: ends missions whose service died."""
