//! Shapes with known answers, shared by the integration tests.
#![allow(clippy::pedantic)]
#![allow(dead_code)]

use _geom::Mesh;

/// A UV sphere of radius `r` at the origin: `rings` latitude bands, `segments` longitudes.
pub fn sphere(r: f64, rings: usize, segments: usize) -> (Vec<[f64; 3]>, Vec<[i64; 3]>) {
    let mut v = vec![[0.0, 0.0, r]];
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            v.push([
                r * theta.sin() * phi.cos(),
                r * theta.sin() * phi.sin(),
                r * theta.cos(),
            ]);
        }
    }
    v.push([0.0, 0.0, -r]);
    let south = (v.len() - 1) as i64;
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as i64;
    let mut f = Vec::new();
    for j in 0..segments {
        f.push([0, ring(1, j), ring(1, j + 1)]);
        f.push([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            f.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            f.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
    }
    (v, f)
}

/// An axis-aligned box with half-extents `h`, centred at the origin, outward faces.
pub fn cuboid(h: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[i64; 3]>) {
    let v: Vec<[f64; 3]> = (0..8)
        .map(|i| {
            [
                if i & 1 == 0 { -h[0] } else { h[0] },
                if i & 2 == 0 { -h[1] } else { h[1] },
                if i & 4 == 0 { -h[2] } else { h[2] },
            ]
        })
        .collect();
    let f = vec![
        [0, 2, 3],
        [0, 3, 1], // z-
        [4, 5, 7],
        [4, 7, 6], // z+
        [0, 1, 5],
        [0, 5, 4], // y-
        [2, 6, 7],
        [2, 7, 3], // y+
        [0, 4, 6],
        [0, 6, 2], // x-
        [1, 3, 7],
        [1, 7, 5], // x+
    ];
    (v, f)
}

/// Exact signed distance to an axis-aligned box with half-extents `h` (negative inside).
pub fn box_sdf(p: [f64; 3], h: [f64; 3]) -> f64 {
    let q: Vec<f64> = (0..3).map(|i| p[i].abs() - h[i]).collect();
    let outside = q.iter().map(|x| x.max(0.0).powi(2)).sum::<f64>().sqrt();
    let inside = q.iter().copied().fold(f64::MIN, f64::max).min(0.0);
    outside + inside
}

pub fn mesh(shape: (Vec<[f64; 3]>, Vec<[i64; 3]>)) -> Mesh {
    Mesh::new(&shape.0, &shape.1).expect("valid test mesh")
}

/// A deterministic pseudo-random generator (SplitMix64) so tests need no extra crate.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    pub fn point(&mut self, lo: f64, hi: f64) -> [f64; 3] {
        [
            self.uniform(lo, hi),
            self.uniform(lo, hi),
            self.uniform(lo, hi),
        ]
    }
}
