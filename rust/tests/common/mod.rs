//! Shapes with known answers, shared by the integration tests.
#![allow(clippy::pedantic)]
#![allow(dead_code)]

use _geom::math::Point3;
use _geom::triangle::closest_point;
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

/// A closed torus about the z axis (major radius `big`, minor `small`): `nu` steps around the
/// axis, `nv` around the tube, two outward triangles per quad.
pub fn torus(big: f64, small: f64, nu: usize, nv: usize) -> (Vec<[f64; 3]>, Vec<[i64; 3]>) {
    let mut v = Vec::with_capacity(nu * nv);
    for i in 0..nu {
        let theta = 2.0 * std::f64::consts::PI * i as f64 / nu as f64;
        for j in 0..nv {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / nv as f64;
            let ring = big + small * phi.cos();
            v.push([ring * theta.cos(), ring * theta.sin(), small * phi.sin()]);
        }
    }
    let id = |i: usize, j: usize| ((i % nu) * nv + j % nv) as i64;
    let mut f = Vec::with_capacity(2 * nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            f.push([a, b, c]);
            f.push([a, c, d]);
        }
    }
    (v, f)
}

/// `count` open boxes (a cuboid without its top, +z, face) on a grid in the z = 0 plane, with
/// half-extents varied by `rng`: a slab of separate, open shells.
pub fn open_boxes(count: usize, rng: &mut Rng) -> (Vec<[f64; 3]>, Vec<[i64; 3]>) {
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for b in 0..count {
        let h = [
            rng.uniform(0.005, 0.015),
            rng.uniform(0.005, 0.015),
            rng.uniform(0.005, 0.015),
        ];
        let (bv, bf) = cuboid(h);
        let centre = [(b % 15) as f64 * 0.04, (b / 15) as f64 * 0.04, 0.0];
        let offset = v.len() as i64;
        v.extend(
            bv.iter()
                .map(|p| [p[0] + centre[0], p[1] + centre[1], p[2] + centre[2]]),
        );
        // Faces 2 and 3 of `cuboid` are the z+ side: leave them out.
        f.extend(
            bf.iter()
                .enumerate()
                .filter(|(i, _)| *i != 2 && *i != 3)
                .map(|(_, t)| t.map(|k| k + offset)),
        );
    }
    (v, f)
}

/// Brute-force exact winding number: every triangle's solid angle summed.
pub fn exact_winding(v: &[[f64; 3]], f: &[[i64; 3]], p: [f64; 3]) -> f64 {
    use _geom::math::point;
    let q = point(p);
    f.iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| point(v[i as usize]));
            _geom::triangle::solid_angle(&q, &a, &b, &c)
        })
        .sum::<f64>()
        / (4.0 * std::f64::consts::PI)
}

/// The distance from `p` to the mesh, the slow way: every triangle's closest point.
pub fn brute_force_distance(mesh: &Mesh, p: &Point3) -> f64 {
    (0..mesh.faces().len() as u32)
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            (closest_point(p, &a, &b, &c).0 - p).norm()
        })
        .fold(f64::INFINITY, f64::min)
}
