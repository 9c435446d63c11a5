//! Small helpers of the dense output: Lagrange interpolation on integer nodes and a tiny
//! linear solve for the power-law fits near the start.

/// Lagrange interpolation through `(j, v[j])`, j = 0..v.len(), at u.
pub fn lagrange(v: &[f64], u: f64) -> f64 {
    (0..v.len())
        .map(|j| {
            let l: f64 = (0..v.len()).filter(|&k| k != j).map(|k| (u - k as f64) / (j as f64 - k as f64)).product();
            l * v[j]
        })
        .sum()
}

/// First and second derivatives at u of the Lagrange polynomial through `(j, v[j])`.
pub fn lagrange_derivatives(v: &[f64], u: f64) -> (f64, f64) {
    let m = v.len();
    let mut d1 = 0.0;
    let mut d2 = 0.0;
    for j in 0..m {
        let den: f64 = (0..m).filter(|&k| k != j).map(|k| j as f64 - k as f64).product();
        // l_j(u) = prod_{k != j} (u - k) / den: its derivatives by the product rule
        let others: Vec<usize> = (0..m).filter(|&k| k != j).collect();
        let mut s1 = 0.0;
        let mut s2 = 0.0;
        for (a, &ka) in others.iter().enumerate() {
            let p1: f64 = others.iter().filter(|&&k| k != ka).map(|&k| u - k as f64).product();
            s1 += p1;
            for &kb in &others[a + 1..] {
                let p2: f64 = others.iter().filter(|&&k| k != ka && k != kb).map(|&k| u - k as f64).product();
                s2 += 2.0 * p2;
            }
        }
        d1 += v[j] * s1 / den;
        d2 += v[j] * s2 / den;
    }
    (d1, d2)
}

/// Gaussian elimination with partial pivoting on an `m x m` system (augmented column 3);
/// None when it is (numerically) singular.
pub fn solve_small(a: &mut [[f64; 4]; 3], m: usize) -> Option<[f64; 3]> {
    for c in 0..m {
        let piv = (c..m).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        a.swap(c, piv);
        if a[c][c].abs() < 1e-9 {
            return None;
        }
        for r in c + 1..m {
            let f = a[r][c] / a[c][c];
            for k in c..4 {
                a[r][k] -= f * a[c][k];
            }
        }
    }
    let mut x = [0.0; 3];
    for c in (0..m).rev() {
        let s: f64 = (c + 1..m).map(|k| a[c][k] * x[k]).sum();
        x[c] = (a[c][3] - s) / a[c][c];
    }
    Some(x)
}

