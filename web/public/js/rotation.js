// Rotations as services/geometry.py has them (docs/physics.md): quaternions (x, y, z, w),
// roll-pitch-yaw about the fixed axes with R = Rz(yaw) Ry(pitch) Rx(roll), rotation angle
// θ = |log R|. Used for the base drift of live states and for the form's orientation fields.

export function multiply([ax, ay, az, aw], [bx, by, bz, bw]) {
  return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
    aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz];
}

export const conjugate = ([x, y, z, w]) => [-x, -y, -z, w];

// The angle of the rotation from q0 to q1 (rad): 2 atan2(|v|, |w|) of q0* ⊗ q1.
export function angleBetween(q0, q1) {
  const [x, y, z, w] = multiply(conjugate(q0), q1);
  return 2 * Math.atan2(Math.hypot(x, y, z), Math.abs(w));
}

export function quaternionToMatrix([x, y, z, w]) {
  return [
    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
  ];
}

export function rpyToMatrix([r, p, y]) {
  const [cr, sr, cp, sp, cy, sy] = [Math.cos(r), Math.sin(r), Math.cos(p), Math.sin(p), Math.cos(y), Math.sin(y)];
  return [
    [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
    [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
    [-sp, cp * sr, cp * cr],
  ];
}

// Eigen's way, as geometry.matrix_to_rpy: yaw first, no threshold at gimbal lock.
export function matrixToRpy(m) {
  const yaw = Math.atan2(m[1][0], m[0][0]);
  const c = Math.cos(yaw);
  const s = Math.sin(yaw);
  const pitch = Math.atan2(-m[2][0], c * m[0][0] + s * m[1][0]);
  const roll = Math.atan2(s * m[0][2] - c * m[1][2], c * m[1][1] - s * m[0][1]);
  return [roll, pitch, yaw];
}

// Shepperd's method: the largest of the four candidates, so no division by a small number.
export function matrixToQuaternion(m) {
  const t = m[0][0] + m[1][1] + m[2][2];
  let q;
  if (t > 0) {
    const s = 2 * Math.sqrt(1 + t);
    q = [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, s / 4];
  } else if (m[0][0] > m[1][1] && m[0][0] > m[2][2]) {
    const s = 2 * Math.sqrt(1 + m[0][0] - m[1][1] - m[2][2]);
    q = [s / 4, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s];
  } else if (m[1][1] > m[2][2]) {
    const s = 2 * Math.sqrt(1 + m[1][1] - m[0][0] - m[2][2]);
    q = [(m[0][1] + m[1][0]) / s, s / 4, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s];
  } else {
    const s = 2 * Math.sqrt(1 + m[2][2] - m[0][0] - m[1][1]);
    q = [(m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, s / 4, (m[1][0] - m[0][1]) / s];
  }
  return q[3] < 0 ? q.map((v) => -v) : q;
}

// Roll, pitch, yaw (rad) of R(q0)ᵀ R(q): how far a body has turned since q0.
export const relativeRpy = (q0, q) => matrixToRpy(quaternionToMatrix(multiply(conjugate(q0), q)));

export const DEG = 180 / Math.PI;
export const RAD = Math.PI / 180;

// A pose's orientation, however it was given (PoseInput: rpy, rpy_deg, quaternion, rotation),
// as a rotation matrix; identity when none.
export function orientationMatrix(pose) {
  if (pose.rotation) return pose.rotation;
  if (pose.quaternion) return quaternionToMatrix(pose.quaternion);
  if (pose.rpy) return rpyToMatrix(pose.rpy);
  if (pose.rpy_deg) return rpyToMatrix(pose.rpy_deg.map((a) => a * RAD));
  return [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
}

const round = (v, digits = 12) => Number(v.toFixed(digits));

// The orientation of `pose` rewritten as `kind` (rpy_deg, rpy, quaternion, rotation, none).
export function convertOrientation(pose, kind) {
  const m = orientationMatrix(pose);
  const out = { position: pose.position };
  if (kind === "rpy_deg") out.rpy_deg = matrixToRpy(m).map((a) => round(a * DEG, 9));
  else if (kind === "rpy") out.rpy = matrixToRpy(m).map((a) => round(a));
  else if (kind === "quaternion") out.quaternion = matrixToQuaternion(m).map((a) => round(a));
  else if (kind === "rotation") out.rotation = m.map((row) => row.map((a) => round(a)));
  return out;
}

export function orientationKind(pose) {
  for (const k of ["rpy_deg", "rpy", "quaternion", "rotation"]) if (pose[k]) return k;
  return "none";
}
