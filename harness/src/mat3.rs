//! 3x3 matrices (rotations, inertia-like tensors) as row-major arrays: the one home of
//! their products, shared by the hand models, the planners and the adapters.

use crate::mesh::Vec3;

/// Row-major: `m[i][j]` is row `i`, column `j`.
pub type Mat3 = [[f64; 3]; 3];

/// The product `a b`.
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// The product `m p`.
pub fn mul_vec(m: &Mat3, p: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2])
}

/// The transpose (a rotation's inverse).
pub fn transpose(a: &Mat3) -> Mat3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| a[j][i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_follow_the_definition() {
        let a = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 10.0]];
        let b = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 2.0]];
        // Row i of a b is sum_k a[i][k] b[k] (by hand).
        assert_eq!(
            mul(&a, &b),
            [[-2.0, 1.0, 6.0], [-5.0, 4.0, 12.0], [-8.0, 7.0, 20.0]]
        );
        assert_eq!(mul_vec(&a, [1.0, 0.0, -1.0]), [-2.0, -2.0, -3.0]);
        assert_eq!(transpose(&a)[0], [1.0, 4.0, 7.0]);
        assert_eq!(
            mul(&transpose(&b), &b),
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 4.0]]
        );
    }
}
