//! Rigid transforms: the object pose of a grasp record (object mesh -> hand frame).

use serde::{Deserialize, Serialize};

use crate::mesh::{add, cross, dot, norm, scale, Vec3};

/// `p_hand = rotation * p_object + translation`; `rotation` is row-major.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation matrix R, row-major.
    pub rotation: [[f64; 3]; 3],
    /// Translation (m), in the hand frame.
    pub translation: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

impl Pose {
    /// The object already in the hand frame: no rotation, no translation.
    pub const IDENTITY: Pose = Pose {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// Whether this is exactly [`Pose::IDENTITY`].
    pub fn is_identity(&self) -> bool {
        *self == Pose::IDENTITY
    }

    /// `R v`: an object-frame direction in hand coordinates.
    pub fn rotate(&self, v: Vec3) -> Vec3 {
        let r = &self.rotation;
        [dot(r[0], v), dot(r[1], v), dot(r[2], v)]
    }

    /// `R^T v`: a hand-frame direction in object coordinates.
    pub fn rotate_inverse(&self, v: Vec3) -> Vec3 {
        let r = &self.rotation;
        let mut out = [0.0; 3];
        for (i, row) in r.iter().enumerate() {
            for k in 0..3 {
                out[k] += row[k] * v[i];
            }
        }
        out
    }

    /// Object-frame point to hand coordinates.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        add(self.rotate(p), self.translation)
    }

    /// Hand-frame point to object coordinates.
    pub fn apply_inverse(&self, p: Vec3) -> Vec3 {
        self.rotate_inverse(crate::mesh::sub(p, self.translation))
    }

    /// The axis-angle of a rotation matrix (the inverse of
    /// [`Pose::rotation_from_axis_angle`]), through its quaternion: stable near pi, and
    /// first order near the identity.
    pub fn axis_angle_from_rotation(r: &[[f64; 3]; 3]) -> Vec3 {
        let tr = r[0][0] + r[1][1] + r[2][2];
        let (w, x, y, z) = if tr > 0.0 {
            let s = (tr + 1.0).sqrt() * 2.0;
            (
                0.25 * s,
                (r[2][1] - r[1][2]) / s,
                (r[0][2] - r[2][0]) / s,
                (r[1][0] - r[0][1]) / s,
            )
        } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
            let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
            (
                (r[2][1] - r[1][2]) / s,
                0.25 * s,
                (r[0][1] + r[1][0]) / s,
                (r[0][2] + r[2][0]) / s,
            )
        } else if r[1][1] > r[2][2] {
            let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
            (
                (r[0][2] - r[2][0]) / s,
                (r[0][1] + r[1][0]) / s,
                0.25 * s,
                (r[1][2] + r[2][1]) / s,
            )
        } else {
            let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
            (
                (r[1][0] - r[0][1]) / s,
                (r[0][2] + r[2][0]) / s,
                (r[1][2] + r[2][1]) / s,
                0.25 * s,
            )
        };
        let (w, v) = if w < 0.0 {
            (-w, [-x, -y, -z])
        } else {
            (w, [x, y, z])
        };
        let s = norm(v);
        if s < 1e-12 {
            return scale(v, 2.0);
        }
        let angle = 2.0 * s.atan2(w);
        scale(v, angle / s)
    }

    /// Rodrigues' formula; `aa` is the rotation axis scaled by the angle (radians).
    pub fn rotation_from_axis_angle(aa: Vec3) -> [[f64; 3]; 3] {
        let theta = norm(aa);
        if theta < 1e-12 {
            // First order, I + [aa]x: exact to O(theta^2).
            return [
                [1.0, -aa[2], aa[1]],
                [aa[2], 1.0, -aa[0]],
                [-aa[1], aa[0], 1.0],
            ];
        }
        let k = scale(aa, 1.0 / theta);
        let (s, c) = theta.sin_cos();
        let t = 1.0 - c;
        [
            [
                c + k[0] * k[0] * t,
                k[0] * k[1] * t - k[2] * s,
                k[0] * k[2] * t + k[1] * s,
            ],
            [
                k[1] * k[0] * t + k[2] * s,
                c + k[1] * k[1] * t,
                k[1] * k[2] * t - k[0] * s,
            ],
            [
                k[2] * k[0] * t - k[1] * s,
                k[2] * k[1] * t + k[0] * s,
                c + k[2] * k[2] * t,
            ],
        ]
    }

    /// Unit quaternion (w, x, y, z) to a rotation matrix; the quaternion is normalised.
    pub fn rotation_from_quat_wxyz(q: [f64; 4]) -> Option<[[f64; 3]; 3]> {
        let n = (q.iter().map(|c| c * c).sum::<f64>()).sqrt();
        if n.is_nan() || n <= 1e-12 {
            return None;
        }
        let [w, x, y, z] = q.map(|c| c / n);
        Some([
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ])
    }

    /// `Some(reason)` when the matrix is not a rotation (orthonormal, det +1) to 1e-4.
    pub fn rotation_defect(r: &[[f64; 3]; 3]) -> Option<String> {
        if r.iter().flatten().any(|c| !c.is_finite()) {
            return Some("the rotation has a NaN or infinite entry".into());
        }
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot(r[i], r[j]) - want).abs() > 1e-4 {
                    return Some("the rotation matrix is not orthonormal".into());
                }
            }
        }
        if dot(cross(r[0], r[1]), r[2]) < 0.0 {
            return Some("the rotation matrix is a reflection (determinant -1)".into());
        }
        None
    }
}
