//! Gauss–Hermite quadrature: nodes and weights for integrals against a normal density,
//! by the Golub–Welsch method (the eigenvalues of the Jacobi matrix of the Hermite
//! polynomials are the nodes; the squared first components of its eigenvectors, the
//! weights).

use nalgebra::{DMatrix, SymmetricEigen};

/// Nodes `z_q` and weights `w_q` (Σ w_q = 1) with `∫ f(z) φ(z) dz ≈ Σ w_q f(z_q)` for the
/// standard normal density φ, exact for polynomials of degree below `2n`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    /// Nodes, ascending.
    pub nodes: Vec<f64>,
    /// Weights, summing to 1.
    pub weights: Vec<f64>,
}

impl Rule {
    /// The `n`-point rule (`n ≥ 1`).
    pub fn new(n: usize) -> Rule {
        let n = n.max(1);
        // Probabilists' Hermite polynomials: the Jacobi matrix has zeros on the diagonal
        // and √k off it.
        let jacobi = DMatrix::from_fn(n, n, |i, j| {
            if i + 1 == j || j + 1 == i {
                (i.max(j) as f64).sqrt()
            } else {
                0.0
            }
        });
        let eig = SymmetricEigen::new(jacobi);
        let mut pairs: Vec<(f64, f64)> = (0..n)
            .map(|k| (eig.eigenvalues[k], eig.eigenvectors[(0, k)].powi(2)))
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = pairs.iter().map(|p| p.1).sum();
        Rule {
            nodes: pairs.iter().map(|p| p.0).collect(),
            weights: pairs.iter().map(|p| p.1 / total).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_moments_are_exact() {
        let r = Rule::new(12);
        let moment = |k: i32| -> f64 {
            r.nodes
                .iter()
                .zip(&r.weights)
                .map(|(z, w)| w * z.powi(k))
                .sum()
        };
        // E z^0 = 1, E z² = 1, E z⁴ = 3, E z⁶ = 15, E z⁸ = 105, odd moments 0.
        for (k, want) in [
            (0, 1.0),
            (2, 1.0),
            (4, 3.0),
            (6, 15.0),
            (8, 105.0),
            (10, 945.0),
        ] {
            assert!(
                (moment(k) - want).abs() < 1e-9 * want,
                "E z^{k} = {}",
                moment(k)
            );
        }
        for k in [1, 3, 5] {
            assert!(moment(k).abs() < 1e-10);
        }
        assert!(r.nodes.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn a_smooth_integral_against_its_closed_form() {
        // E[e^{a z}] = e^{a²/2}.
        let r = Rule::new(16);
        for a in [0.3, 1.0, 2.0] {
            let got: f64 = r
                .nodes
                .iter()
                .zip(&r.weights)
                .map(|(z, w)| w * (a * z).exp())
                .sum();
            assert!((got - (a * a / 2.0f64).exp()).abs() < 1e-8, "a {a}: {got}");
        }
        assert_eq!(Rule::new(1).nodes, vec![0.0]);
    }
}
