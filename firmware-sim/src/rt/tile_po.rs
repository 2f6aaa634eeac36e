//! Tile paths by physical optics (DESIGN.md §4), in the tile's own frame: the plate lies
//! in the local z = 0 plane with its normal along local +z, and the transmitter and
//! receiver are given in that frame.
//!
//! h = (j/4π) ∫_S ((cos θ_i + cos θ_s)/2) · e^{−jk(d1(r)+d2(r))} / (d1(r)·d2(r)) dS
//!
//! is the scalar channel of a flat perfectly conducting plate, normalized so that |h|²
//! is a power gain between isotropic antennas (the large-plate limit is the image-source
//! Friis gain (λ/(4π(d1+d2)))², the far field the bistatic radar equation).
//!
//! **Evaluation.** The polygon is fanned into triangles from its vertex mean, each split
//! into n² sub-triangles (6·n² for the hexagon). Phase, amplitude 1/(d1·d2) and
//! obliquity are evaluated exactly at the sub-triangle vertices (each shared vertex
//! once); on each sub-triangle the phase is linearized as the plane through its three
//! vertex phases, the amplitude is the mean of its vertex amplitudes (the centroid value
//! to second order), and the linear-phase integral is taken in closed form as 2A times
//! the second divided difference of exp over the three vertex phases, in a form that
//! stays exact when the phase gradient vanishes or is perpendicular to an edge (the
//! specular case), with a Taylor branch when the phases nearly coincide.
//!
//! The linearization interpolates the vertex phases rather than taking the tangent
//! plane at each centroid: both leave the same O(ψ₁/n²) quadratic residual, so the
//! subdivision rule is unchanged, but tangent planes disagree at shared vertices, and
//! off specular (where the true integral is only the plate's corner terms) those
//! mismatches add spurious vertex terms that did not converge (0.17 dB between n = 8
//! and n = 12 in a −26 dB side lobe). The interpolant is continuous across
//! sub-triangles, so interior vertex terms cancel exactly.
//!
//! The phase is referenced to the fan centre, so h carries no absolute phase (only |h|²
//! is used: tiles add incoherently).

use core::cell::RefCell;

use glam::{DVec2, DVec3};
use num_complex::Complex64;

use crate::rt::trig::sin_cos;

/// Below this spread of the three vertex phases (radians) the divided difference is
/// summed as a Taylor series.
const TAYLOR_SPREAD_RAD: f64 = 0.5;
/// Taylor terms kept; with the offsets below 0.5 rad the first dropped term is
/// < 2e-10 of the result.
const TAYLOR_TERMS: usize = 11;
/// 1/(k+2)! for k = 0 …
const INV_FACTORIAL_PLUS_2: [f64; TAYLOR_TERMS] = {
    let mut t = [0.0; TAYLOR_TERMS];
    let mut f = 2.0;
    let mut k = 0;
    while k < TAYLOR_TERMS {
        t[k] = 1.0 / f;
        f *= (k + 3) as f64;
        k += 1;
    }
    t
};
/// Below this phase difference (radians) a first divided difference is formed from
/// sin/cos of the difference instead of the difference of the two exponentials.
const CLOSE_PAIR_RAD: f64 = 0.25;

/// The most sub-triangles per fan-triangle edge [`po_plate_channel`] evaluates.
pub const MAX_PLATE_SUBDIVISIONS: usize = 256;

/// φ1(jx) = (e^{jx} − 1)/(jx) = sin x / x + j(1 − cos x)/x, exact at x = 0.
fn phi1_imaginary(x: f64) -> Complex64 {
    if x.abs() < 1e-4 {
        let x2 = x * x;
        Complex64::new(1.0 - x2 / 6.0, x * (0.5 - x2 / 24.0))
    } else {
        let (s, c) = sin_cos(x);
        Complex64::new(s / x, (1.0 - c) / x)
    }
}

/// exp[j·p_a, j·p_b] from the phases and their exponentials e = e^{jp}.
#[inline]
fn first_divided_difference(pa: f64, ea: Complex64, pb: f64, eb: Complex64) -> Complex64 {
    let x = pb - pa;
    if x.abs() < CLOSE_PAIR_RAD {
        ea * phi1_imaginary(x)
    } else {
        // (eb − ea)/(jx) = −j(eb − ea)/x.
        let d = eb - ea;
        Complex64::new(d.im / x, -d.re / x)
    }
}

/// The second divided difference of exp over the nodes j·p0, j·p1, j·p2, given the
/// phases (radians) and their exponentials `exps[i]` = e^{j·p_i}: exp[jp0, jp1, jp2],
/// so that ∫_T e^{jψ} dS = 2A · exp[jp0, jp1, jp2] for a phase ψ linear on a triangle of
/// area A with vertex values p_i.
///
/// Nearly coincident phases (spread < 0.5 rad) use the Taylor series around p0,
/// e^{jp0} Σ_k j^k h_k(0, w1, w2)/(k+2)! with w_i = p_i − p0 and h_k the complete
/// homogeneous symmetric polynomial; otherwise the widest pair goes in the denominator,
/// (exp[z_m, z_hi] − exp[z_m, z_lo])/(z_hi − z_lo), with first divided differences that
/// do not cancel, so no branch divides by a small difference.
pub fn exp_second_divided_difference_with(phases_rad: [f64; 3], exps: [Complex64; 3]) -> Complex64 {
    let [p0, p1, p2] = phases_rad;
    let (lo, hi) = {
        let (mut lo, mut hi) = (0, 0);
        for i in 1..3 {
            if phases_rad[i] < phases_rad[lo] {
                lo = i;
            }
            if phases_rad[i] >= phases_rad[hi] {
                hi = i;
            }
        }
        if lo == hi { (0, 1) } else { (lo, hi) }
    };
    let spread = phases_rad[hi] - phases_rad[lo];
    if spread < TAYLOR_SPREAD_RAD {
        let (w1, w2) = (p1 - p0, p2 - p0);
        // a_k = w1^k, b_k = h_k(w1, w2) = h_k(0, w1, w2).
        let (mut a, mut b) = (1.0, 1.0);
        let (mut re, mut im) = (0.0, 0.0);
        for (k, inv) in INV_FACTORIAL_PLUS_2.iter().enumerate() {
            if k > 0 {
                a *= w1;
                b = a + w2 * b;
            }
            let term = b * inv;
            match k % 4 {
                0 => re += term,
                1 => im += term,
                2 => re -= term,
                _ => im -= term,
            }
        }
        return exps[0] * Complex64::new(re, im);
    }
    let m = 3 - lo - hi;
    let to_hi = first_divided_difference(phases_rad[m], exps[m], phases_rad[hi], exps[hi]);
    let to_lo = first_divided_difference(phases_rad[m], exps[m], phases_rad[lo], exps[lo]);
    // (to_hi − to_lo)/(j·spread) = −j(to_hi − to_lo)/spread.
    let d = to_hi - to_lo;
    Complex64::new(d.im / spread, -d.re / spread)
}

/// [`exp_second_divided_difference_with`], computing the exponentials itself.
pub fn exp_second_divided_difference(phases_rad: [f64; 3]) -> Complex64 {
    let exps = phases_rad.map(|p| {
        let (s, c) = sin_cos(p);
        Complex64::new(c, s)
    });
    exp_second_divided_difference_with(phases_rad, exps)
}

/// ∫_T e^{jψ} dS over a triangle of area `area_m2` with ψ linear, taking the values
/// `phases_rad` at the three vertices.
pub fn linear_phase_triangle_integral(area_m2: f64, phases_rad: [f64; 3]) -> Complex64 {
    exp_second_divided_difference(phases_rad) * (2.0 * area_m2)
}

/// Sub-triangles per fan-triangle edge from the quadratic-phase residual rule of
/// DESIGN.md §4: ψ₁ = k·R²·(1/d1 + 1/d2)/6 and n = max(1, ⌈√(ψ₁/ψ_tol)⌉), capped at
/// `max_subdivisions`. `radius_m` is the polygon's circumradius, `d1_m`/`d2_m` the
/// distances from its centre to the transmitter and receiver.
pub fn subdivisions(
    wavenumber_rad_per_m: f64,
    radius_m: f64,
    d1_m: f64,
    d2_m: f64,
    tolerance_rad: f64,
    max_subdivisions: usize,
) -> usize {
    let psi1 = wavenumber_rad_per_m * radius_m * radius_m * (1.0 / d1_m + 1.0 / d2_m) / 6.0;
    let n = (psi1 / tolerance_rad).sqrt().ceil();
    if n.is_finite() { (n as usize).clamp(1, max_subdivisions.max(1)) } else { max_subdivisions }
}

/// The six vertices of a flat regular hexagon of circumradius `circumradius_m` in the
/// tile's local x-y plane, at angles 90° + 60°·m (the convention of
/// `tessera_shared::geometry::hexagon_vertices`).
pub fn hexagon_local_vertices(circumradius_m: f64) -> [DVec2; 6] {
    core::array::from_fn(|m| {
        let a = core::f64::consts::FRAC_PI_2 + m as f64 * core::f64::consts::FRAC_PI_3;
        DVec2::new(circumradius_m * a.cos(), circumradius_m * a.sin())
    })
}

/// Phase, its exponential and the amplitude at one grid point of the plate.
#[derive(Clone, Copy, Debug, Default)]
struct Sample {
    phase: f64,
    exp: Complex64,
    amplitude: f64,
}

/// The integrand at plate point `q` (local x-y) for `source`/`receiver` whose distances
/// to the fan centre are `ref1`/`ref2`. The phase −k(d1 + d2 − ref1 − ref2) is formed
/// without cancellation: d − ref = (|q|² − 2 q·p)/(d + ref).
#[inline]
fn sample(q: DVec2, source: DVec3, receiver: DVec3, k: f64, ref1: f64, ref2: f64) -> Sample {
    let q3 = DVec3::new(q.x, q.y, 0.0);
    let (d1, d2) = ((source - q3).length(), (receiver - q3).length());
    let q2 = q.length_squared();
    let delta1 = (q2 - 2.0 * (q.x * source.x + q.y * source.y)) / (d1 + ref1);
    let delta2 = (q2 - 2.0 * (q.x * receiver.x + q.y * receiver.y)) / (d2 + ref2);
    let phase = -k * (delta1 + delta2);
    let (s, c) = sin_cos(phase);
    let (inv1, inv2) = (1.0 / d1, 1.0 / d2);
    Sample {
        phase,
        exp: Complex64::new(c, s),
        amplitude: 0.5 * (source.z * inv1 + receiver.z * inv2) * inv1 * inv2,
    }
}

/// One sub-triangle's amplitude-weighted exp[jψ_a, jψ_b, jψ_c] (without the 2A).
#[inline]
fn sub_triangle(a: &Sample, b: &Sample, c: &Sample) -> Complex64 {
    let dd = exp_second_divided_difference_with([a.phase, b.phase, c.phase], [a.exp, b.exp, c.exp]);
    dd * ((a.amplitude + b.amplitude + c.amplitude) / 3.0)
}

thread_local! {
    /// Per-thread sample buffer of [`po_plate_channel`]: grows to the largest plate grid
    /// seen, then is reused, so evaluating allocates nothing.
    static SCRATCH: RefCell<Vec<Sample>> = const { RefCell::new(Vec::new()) };
}

/// The physical-optics channel h of a convex plate, local frame.
///
/// `vertices` are the plate's corners in the local x-y plane, in order around it,
/// relative to an origin at their mean. `source` and `receiver` are in the local frame;
/// both must be in front (z > 0), else the plate is seen from behind and h = 0.
/// `wavenumber_rad_per_m` is k = 2π/λ and `subdivisions` the n of the 6·n² rule (n²
/// sub-triangles per fan triangle, at most [`MAX_PLATE_SUBDIVISIONS`]).
///
/// The integrand is sampled once per grid vertex: the centre, n per spoke (centre to
/// polygon vertex), and the interior of each fan triangle row by row.
pub fn po_plate_channel(
    vertices: &[DVec2],
    source: DVec3,
    receiver: DVec3,
    wavenumber_rad_per_m: f64,
    subdivisions: usize,
) -> Complex64 {
    po_plate_channel_over(vertices, source, receiver, wavenumber_rad_per_m, subdivisions, ALL_FANS)
}

/// Bit e of a fan mask stands for fan triangle e of a plate: its centre, `vertices[e]`
/// and `vertices[e + 1]` (partial visibility: only the fans that see both ends
/// reflect).
pub const ALL_FANS: u8 = u8::MAX;

/// [`po_plate_channel`] over the fan triangles of the plate whose bit is set in `fans`
/// (see [`ALL_FANS`]); the others are in shadow and contribute nothing.
pub fn po_plate_channel_over(
    vertices: &[DVec2],
    source: DVec3,
    receiver: DVec3,
    wavenumber_rad_per_m: f64,
    subdivisions: usize,
    fans: u8,
) -> Complex64 {
    let m = vertices.len();
    if source.z <= 0.0 || receiver.z <= 0.0 || !(3..=8).contains(&m) || fans == 0 {
        return Complex64::new(0.0, 0.0);
    }
    let k = wavenumber_rad_per_m;
    let n = subdivisions.clamp(1, MAX_PLATE_SUBDIVISIONS);
    let inv_n = 1.0 / n as f64;
    let (ref1, ref2) = (source.length(), receiver.length());
    let at = |q: DVec2| sample(q, source, receiver, k, ref1, ref2);
    let stride = n + 1;
    SCRATCH.with_borrow_mut(|buf| {
        let needed = (m + 2) * stride;
        if buf.len() < needed {
            buf.resize(needed, Sample::default());
        }
        let (spokes, rows) = buf.split_at_mut(m * stride);
        let (lower, upper) = rows.split_at_mut(stride);
        let (mut lower, mut upper) = (lower, &mut upper[..stride]);
        // spokes[e·stride + i] = the integrand at vertices[e]·i/n.
        let centre = at(DVec2::ZERO);
        for (e, v) in vertices.iter().enumerate() {
            spokes[e * stride] = centre;
            for i in 1..=n {
                spokes[e * stride + i] = at(*v * (i as f64 * inv_n));
            }
        }
        let mut sum = Complex64::new(0.0, 0.0);
        for e in (0..m).filter(|e| fans & (1 << e) != 0) {
            let next = (e + 1) % m;
            let a = vertices[e] * inv_n;
            let b = vertices[next] * inv_n;
            let sub_area = 0.5 * (a.x * b.y - a.y * b.x).abs();
            // Grid P(i, j) = i·a + j·b; row 0 is the spoke towards `next`, and P(i, 0)
            // is on the spoke towards `e`.
            lower.copy_from_slice(&spokes[next * stride..(next + 1) * stride]);
            let mut fan_sum = Complex64::new(0.0, 0.0);
            for i in 0..n {
                let width = n - i; // row i + 1 has `width` points
                upper[0] = spokes[e * stride + i + 1];
                let row = a * (i + 1) as f64;
                for (j, s) in upper.iter_mut().enumerate().take(width).skip(1) {
                    *s = at(row + b * j as f64);
                }
                for j in 0..width {
                    // Up: P(i, j), P(i+1, j), P(i, j+1).
                    fan_sum += sub_triangle(&lower[j], &upper[j], &lower[j + 1]);
                    if j + 1 < width {
                        // Down: P(i+1, j), P(i+1, j+1), P(i, j+1).
                        fan_sum += sub_triangle(&upper[j], &upper[j + 1], &lower[j + 1]);
                    }
                }
                core::mem::swap(&mut lower, &mut upper);
            }
            sum += fan_sum * (2.0 * sub_area);
        }
        // (j/4π) · Σ.
        Complex64::new(0.0, 1.0 / (4.0 * core::f64::consts::PI)) * sum
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAMBDA: f64 = 4.996_540_966_666_667e-3;

    fn k() -> f64 {
        core::f64::consts::TAU / LAMBDA
    }

    /// Brute-force ∫_T e^{jψ} dS with ψ linear, by the midpoint rule on a fine grid of
    /// the triangle's barycentric coordinates.
    fn brute(v: [DVec2; 3], phases: [f64; 3], m: usize) -> Complex64 {
        let area = 0.5 * ((v[1] - v[0]).perp_dot(v[2] - v[0])).abs();
        let mut sum = Complex64::new(0.0, 0.0);
        let mut count = 0.0;
        for i in 0..m {
            for j in 0..m - i {
                // Up cell centroid and, when it exists, down cell centroid.
                for (u, w) in [
                    (i as f64 + 1.0 / 3.0, j as f64 + 1.0 / 3.0),
                    (i as f64 + 2.0 / 3.0, j as f64 + 2.0 / 3.0),
                ] {
                    if u + w > m as f64 {
                        continue;
                    }
                    let (u, w) = (u / m as f64, w / m as f64);
                    let psi = phases[0] + u * (phases[1] - phases[0]) + w * (phases[2] - phases[0]);
                    sum += Complex64::new(psi.cos(), psi.sin());
                    count += 1.0;
                }
            }
        }
        sum * (area / count)
    }

    #[test]
    fn closed_form_matches_brute_quadrature() {
        let tri = [DVec2::new(0.0, 0.0), DVec2::new(0.03, 0.005), DVec2::new(0.01, 0.04)];
        let area = 0.5 * (tri[1] - tri[0]).perp_dot(tri[2] - tri[0]).abs();
        let cases: [[f64; 3]; 8] = [
            [0.3, 0.3, 0.3],             // zero gradient
            [1.0, 1.0, 7.0],             // gradient perpendicular to edge 0–1
            [2.0, 9.0, 2.0],             // perpendicular to edge 0–2
            [-4.0, 5.0, 5.0],            // perpendicular to edge 1–2
            [0.0, 0.2, 0.45],            // Taylor branch, general
            [0.0, 0.49, 0.5000001],      // just across the branch boundary
            [0.0, 12.0, -7.0],           // large general gradient
            [1e4, 1e4 + 3.0, 1e4 - 2.0], // large absolute phase
        ];
        for p in cases {
            let closed = linear_phase_triangle_integral(area, p);
            let b = brute(tri, p, 600);
            assert!((closed - b).norm() < 2e-4 * area, "{p:?}: {closed} vs {b}");
        }
        // Exact values: zero gradient → A·e^{jp}.
        let z = linear_phase_triangle_integral(area, [0.3, 0.3, 0.3]);
        assert!((z - Complex64::new(0.3f64.cos(), 0.3f64.sin()) * area).norm() < 1e-15);
    }

    #[test]
    fn the_two_branches_agree_at_their_boundary() {
        for p in [[0.0, 0.25, 0.4999999], [0.0, 0.25, 0.5000001]] {
            let taylor_side = exp_second_divided_difference([0.0, 0.25, 0.4999999]);
            let direct_side = exp_second_divided_difference([0.0, 0.25, 0.5000001]);
            assert!((taylor_side - direct_side).norm() < 1e-7, "{p:?}");
        }
        // The textbook three-term formula in a well-conditioned case.
        let p = [0.0, 2.0, 5.0];
        let e = |x: f64| Complex64::new(x.cos(), x.sin());
        let j = Complex64::i();
        let (z0, z1, z2) = (j * p[0], j * p[1], j * p[2]);
        let textbook = e(p[0]) / ((z0 - z1) * (z0 - z2))
            + e(p[1]) / ((z1 - z0) * (z1 - z2))
            + e(p[2]) / ((z2 - z0) * (z2 - z1));
        assert!((exp_second_divided_difference(p) - textbook).norm() < 1e-14);
    }

    fn hexagon_area(r: f64) -> f64 {
        1.5 * 3f64.sqrt() * r * r
    }

    fn po_db(r: f64, source: DVec3, receiver: DVec3) -> f64 {
        let n = subdivisions(k(), r, source.length(), receiver.length(), 0.1, 64);
        let h = po_plate_channel(&hexagon_local_vertices(r), source, receiver, k(), n);
        10.0 * h.norm_sqr().log10()
    }

    #[test]
    fn far_field_matches_the_bistatic_radar_equation() {
        let r = 0.118;
        let area = hexagon_area(r);
        for incidence_deg in [0.0f64, 30.0, 50.0] {
            let t = incidence_deg.to_radians();
            let (d1, d2) = (1000.0, 1500.0);
            let source = DVec3::new(d1 * t.sin(), 0.0, d1 * t.cos());
            let receiver = DVec3::new(-d2 * t.sin(), 0.0, d2 * t.cos());
            let sigma =
                4.0 * core::f64::consts::PI * area * area * t.cos().powi(2) / LAMBDA.powi(2);
            let radar = sigma * LAMBDA * LAMBDA
                / ((4.0 * core::f64::consts::PI).powi(3) * d1 * d1 * d2 * d2);
            let got = po_db(r, source, receiver);
            assert!(
                (got - 10.0 * radar.log10()).abs() < 0.1,
                "{incidence_deg}°: {got} vs {}",
                10.0 * radar.log10()
            );
        }
    }

    /// PO minus image-source Friis, dB, for `plate` with the specular point at its
    /// centre; n from the rule with ψ_tol/4 (a plate many Fresnel zones wide needs a
    /// tighter tolerance than a tile, which is about one zone wide).
    fn ripple_db(plate: &[DVec2], radius: f64, incidence_deg: f64) -> f64 {
        let t = incidence_deg.to_radians();
        let (d1, d2) = (4.0, 6.0);
        let source = DVec3::new(d1 * t.sin(), 0.0, d1 * t.cos());
        let receiver = DVec3::new(-d2 * t.sin(), 0.0, d2 * t.cos());
        let n = subdivisions(k(), radius, d1, d2, 0.025, MAX_PLATE_SUBDIVISIONS);
        let po = 10.0 * po_plate_channel(plate, source, receiver, k(), n).norm_sqr().log10();
        po - 10.0 * crate::rt::path::friis_gain(LAMBDA, d1 + d2).log10()
    }

    #[test]
    fn large_plates_tend_to_image_source_friis_with_a_shrinking_ripple() {
        let (d1, d2) = (4.0, 6.0);
        let fresnel_radius = (LAMBDA * d1 * d2 / (d1 + d2)).sqrt();
        let square = |w: f64| {
            vec![DVec2::new(w, w), DVec2::new(-w, w), DVec2::new(-w, -w), DVec2::new(w, -w)]
        };
        let hexagon = |w: f64| hexagon_local_vertices(w).to_vec();
        // Half-width W (square) or circumradius W (hexagon) from 4 to 13 Fresnel radii.
        let samples = 120;
        for (name, plate, radius_factor) in [
            ("square", &square as &dyn Fn(f64) -> Vec<DVec2>, 2f64.sqrt()),
            ("hexagon", &hexagon, 1.0),
        ] {
            for incidence_deg in [0.0, 35.0] {
                let ripple: Vec<f64> = (0..samples)
                    .map(|i| {
                        let w = fresnel_radius * (4.0 + 9.0 * i as f64 / (samples - 1) as f64);
                        ripple_db(&plate(w), w * radius_factor, incidence_deg)
                    })
                    .collect();
                let mean = ripple.iter().sum::<f64>() / samples as f64;
                assert!(mean.abs() < 0.1, "{name} {incidence_deg}°: mean ripple {mean} dB");
                let envelope = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let third = samples / 3;
                let (small, large) =
                    (envelope(&ripple[..third]), envelope(&ripple[samples - third..]));
                assert!(
                    large < 0.75 * small,
                    "{name} {incidence_deg}°: envelope {small} → {large}"
                );
                assert!(large > 0.2, "{name} {incidence_deg}°: the ripple is physics, not zero");
            }
        }
    }

    /// Source and receivers at conference-room distances: the specular direction and
    /// receivers moved off it by 0.1 … 0.8 m at 9 m (down to 35 dB below the peak).
    fn main_lobe_cases() -> Vec<(DVec3, DVec3)> {
        let source = DVec3::new(2.0, 1.0, 7.0);
        let specular = DVec3::new(-2.0, -1.0, 7.0).normalize() * 9.0;
        [0.0, 0.1, 0.2, 0.3, 0.5, 0.8]
            .iter()
            .map(|&off| (source, specular + DVec3::new(off, 0.5 * off, 0.0)))
            .collect()
    }

    #[test]
    fn raising_n_past_the_rule_changes_less_than_a_tenth_of_a_db() {
        let v = hexagon_local_vertices(0.118);
        let db = |s: DVec3, r: DVec3, n: usize| {
            10.0 * po_plate_channel(&v, s, r, k(), n).norm_sqr().log10()
        };
        for (source, receiver) in main_lobe_cases() {
            let rule = subdivisions(k(), 0.118, source.length(), receiver.length(), 0.1, 64);
            assert_eq!(rule, 3);
            let at_rule = db(source, receiver, rule);
            for n in [4, 6, 11, 24] {
                let d = (db(source, receiver, n) - at_rule).abs();
                assert!(d < 0.1, "{receiver}: n = {rule} → {n} changes {d} dB");
            }
        }
    }

    #[test]
    fn one_subdivision_is_off_away_from_focus() {
        // Why the rule matters: n = 1 misses by more than 1 dB off the focus.
        let v = hexagon_local_vertices(0.118);
        let (s, r) = main_lobe_cases()[5];
        let db = |n: usize| 10.0 * po_plate_channel(&v, s, r, k(), n).norm_sqr().log10();
        assert!((db(1) - db(24)).abs() > 1.0, "{} vs {}", db(1), db(24));
    }

    #[test]
    fn swapping_transmitter_and_receiver_gives_the_same_power() {
        let v = hexagon_local_vertices(0.118);
        for (s, r) in [
            (DVec3::new(2.0, 1.0, 7.0), DVec3::new(-3.0, -1.5, 9.0)),
            (DVec3::new(0.3, -2.0, 4.0), DVec3::new(5.0, 3.0, 2.0)),
        ] {
            let n = subdivisions(k(), 0.118, s.length(), r.length(), 0.1, 64);
            let a = po_plate_channel(&v, s, r, k(), n).norm_sqr();
            let b = po_plate_channel(&v, r, s, k(), n).norm_sqr();
            assert!((10.0 * (a / b).log10()).abs() < 1e-9, "{a} vs {b}");
        }
    }

    #[test]
    fn seen_from_behind_is_zero() {
        let v = hexagon_local_vertices(0.118);
        let h = po_plate_channel(&v, DVec3::new(0.0, 0.0, -3.0), DVec3::new(0.0, 1.0, 3.0), k(), 3);
        assert_eq!(h.norm(), 0.0);
    }

    #[test]
    fn conference_distances_give_n_3() {
        // AP → east array ≈ 7.6 m, array → room centre ≈ 10 m.
        assert_eq!(subdivisions(k(), 0.118, 7.6, 10.0, 0.1, 64), 3);
    }

    #[test]
    fn the_fans_add_up_to_the_plate_and_a_shadowed_plate_is_dark() {
        let v = hexagon_local_vertices(0.118);
        let (s, r) = (DVec3::new(0.3, -0.2, 2.5), DVec3::new(-1.0, 0.4, 3.0));
        let whole = po_plate_channel(&v, s, r, k(), 3);
        let sum: Complex64 = (0..6).map(|e| po_plate_channel_over(&v, s, r, k(), 3, 1 << e)).sum();
        assert!((sum - whole).norm() < 1e-12 * whole.norm(), "{sum} vs {whole}");
        assert_eq!(po_plate_channel_over(&v, s, r, k(), 3, 0), Complex64::new(0.0, 0.0));
        // Half the plate in shadow keeps about a quarter of the specular power.
        let (s, r) = (DVec3::new(-1.0, 0.0, 2.0), DVec3::new(1.0, 0.0, 2.0));
        let full = po_plate_channel(&v, s, r, k(), 3).norm_sqr();
        let half = po_plate_channel_over(&v, s, r, k(), 3, 0b000111).norm_sqr();
        assert!(half > 0.15 * full && half < 0.4 * full, "{half} of {full}");
    }
}
