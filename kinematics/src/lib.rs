//! A serial arm's kinematics from its URDF (filled in by the next commit).
