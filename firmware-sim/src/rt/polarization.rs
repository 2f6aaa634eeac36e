//! The unpolarized power of a chain of specular reflections, with both polarizations
//! tracked exactly through every bounce.
//!
//! Each bounce has its own plane of incidence, so the TE/TM basis in which its Fresnel
//! coefficients are diagonal turns between bounces. With the basis of Sionna RT's
//! technical report, e_s = k_in × n / |k_in × n|, e_p,in = e_s × k_in and
//! e_p,out = e_s × k_out, a bounce maps the field (E_s, E_p) to (Γ_TE·E_s, Γ_TM·E_p), and
//! between two bounces the field is re-expressed in the next basis by the 2 × 2 rotation
//! of dot products between the two bases (both orthonormal and perpendicular to the ray).
//! The chain is the Jones matrix J = D_n·R_n·…·R_2·D_1 and, for an unpolarized transmitter
//! received on both polarizations, the power gain is ‖J‖²_F / 2.
//!
//! One bounce gives (|Γ_TE|² + |Γ_TM|²)/2, the per-bounce average
//! ([`FresnelCoefficients::power_reflectance`]). Two bounces give
//! ½[cos²ψ(|Γ₁TE Γ₂TE|² + |Γ₁TM Γ₂TM|²) + sin²ψ(|Γ₁TE Γ₂TM|² + |Γ₁TM Γ₂TE|²)] with ψ the
//! angle between the two planes of incidence; the product of the two per-bounce
//! averages is the special case ψ = 45°.

use glam::DVec3;
use num_complex::Complex64;

use crate::rt::fresnel::FresnelCoefficients;

/// One specular reflection: the ray's directions before and after it, the surface normal
/// (either side) and the surface's Fresnel coefficients at this incidence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounce {
    /// Unit direction of travel arriving at the surface.
    pub incoming: DVec3,
    /// Unit direction of travel leaving the surface.
    pub outgoing: DVec3,
    /// Unit normal of the surface.
    pub normal: DVec3,
    /// TE and TM amplitude coefficients at this angle of incidence.
    pub coefficients: FresnelCoefficients,
}

/// A 2 × 2 complex matrix, row-major.
type Jones = [[Complex64; 2]; 2];

/// The TE direction of a bounce: k_in × n normalized, or any unit vector perpendicular
/// to k_in at normal incidence (where TE and TM coincide).
fn te_direction(incoming: DVec3, normal: DVec3) -> DVec3 {
    incoming.cross(normal).try_normalize().unwrap_or_else(|| incoming.any_orthonormal_vector())
}

/// The unpolarized power gain ‖J‖²_F / 2 of the reflections `bounces`, in travel order
/// (1 for an empty chain). Exact for any number of bounces.
pub fn unpolarized_power_gain(bounces: impl IntoIterator<Item = Bounce>) -> f64 {
    let zero = Complex64::new(0.0, 0.0);
    let mut jones: Jones = [[Complex64::new(1.0, 0.0), zero], [zero, Complex64::new(1.0, 0.0)]];
    // (e_s, e_p,out) of the previous bounce.
    let mut previous: Option<(DVec3, DVec3)> = None;
    for b in bounces {
        let s = te_direction(b.incoming, b.normal);
        let p_in = s.cross(b.incoming);
        if let Some((s_prev, p_prev)) = previous {
            let r = [[s.dot(s_prev), s.dot(p_prev)], [p_in.dot(s_prev), p_in.dot(p_prev)]];
            jones = core::array::from_fn(|i| {
                core::array::from_fn(|j| jones[0][j] * r[i][0] + jones[1][j] * r[i][1])
            });
        }
        for (row, gamma) in jones.iter_mut().zip([b.coefficients.te, b.coefficients.tm]) {
            row.iter_mut().for_each(|z| *z *= gamma);
        }
        previous = Some((s, s.cross(b.outgoing)));
    }
    0.5 * jones.iter().flatten().map(|z| z.norm_sqr()).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::fresnel::fresnel_reflection;

    /// A bounce of the ray `incoming` off a surface of normal `normal` and permittivity
    /// `eps` (the outgoing direction is the mirror direction).
    fn bounce(incoming: DVec3, normal: DVec3, eps: Complex64) -> Bounce {
        let k = incoming.normalize();
        let outgoing = k - 2.0 * k.dot(normal) * normal;
        Bounce {
            incoming: k,
            outgoing,
            normal,
            coefficients: fresnel_reflection(eps, k.dot(normal).abs()),
        }
    }

    const CONCRETE: Complex64 = Complex64::new(5.24, -0.46);
    const GLASS: Complex64 = Complex64::new(6.27, -0.8);

    #[test]
    fn one_bounce_is_the_te_tm_average() {
        for k in
            [DVec3::new(1.0, 0.0, -1.0), DVec3::new(0.3, 0.2, -1.0), DVec3::new(0.0, 0.0, -1.0)]
        {
            let b = bounce(k, DVec3::Z, CONCRETE);
            let want = b.coefficients.power_reflectance();
            assert!((unpolarized_power_gain([b]) - want).abs() < 1e-15);
        }
        assert_eq!(unpolarized_power_gain([]), 1.0);
    }

    #[test]
    fn two_bounces_match_the_closed_form_per_polarization() {
        // Floor, then a wall x = const: the planes of incidence are tilted against each
        // other, so TE of the first bounce is part TE, part TM at the second.
        let first = bounce(DVec3::new(0.6, 0.5, -0.8), DVec3::Z, CONCRETE);
        let second = bounce(first.outgoing, DVec3::NEG_X, GLASS);
        let n1 = first.incoming.cross(first.normal).normalize();
        let n2 = second.incoming.cross(second.normal).normalize();
        let cos2 = n1.dot(n2).powi(2);
        let sin2 = 1.0 - cos2;
        assert!(sin2 > 0.1 && cos2 > 0.1, "the test wants mixing: cos²ψ = {cos2}");
        let (a, b) = (first.coefficients, second.coefficients);
        let p = |x: Complex64, y: Complex64| (x * y).norm_sqr();
        let want =
            0.5 * (cos2 * (p(a.te, b.te) + p(a.tm, b.tm)) + sin2 * (p(a.te, b.tm) + p(a.tm, b.te)));
        let got = unpolarized_power_gain([first, second]);
        assert!((got / want - 1.0).abs() < 1e-12, "{got} vs {want}");
        // And it is not the product of the per-bounce averages.
        let averaged = a.power_reflectance() * b.power_reflectance();
        assert!((got / averaged - 1.0).abs() > 0.01, "{got} vs {averaged}");
    }

    #[test]
    fn coplanar_bounces_keep_each_polarization() {
        // Two walls x and y in a horizontal plane: both planes of incidence are the
        // horizontal plane, so TE stays TE.
        let first = bounce(DVec3::new(1.0, 0.4, 0.0), DVec3::NEG_X, CONCRETE);
        let second = bounce(first.outgoing, DVec3::NEG_Y, GLASS);
        let (a, b) = (first.coefficients, second.coefficients);
        let want = 0.5 * ((a.te * b.te).norm_sqr() + (a.tm * b.tm).norm_sqr());
        assert!((unpolarized_power_gain([first, second]) / want - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_lossless_mirror_chain_keeps_all_the_power_and_loss_never_gains() {
        let mirror = Complex64::new(1.0, -1e12);
        let mut chain = vec![bounce(DVec3::new(0.6, 0.5, -0.8), DVec3::Z, mirror)];
        for normal in [DVec3::NEG_X, DVec3::NEG_Y] {
            let last = chain.last().unwrap().outgoing;
            chain.push(bounce(last, normal, mirror));
        }
        let g = unpolarized_power_gain(chain.iter().copied());
        assert!((g - 1.0).abs() < 1e-4, "{g}");
        let lossy: Vec<Bounce> = chain
            .iter()
            .map(|b| Bounce {
                coefficients: fresnel_reflection(CONCRETE, b.incoming.dot(b.normal).abs()),
                ..*b
            })
            .collect();
        let g = unpolarized_power_gain(lossy.iter().copied());
        let bound: f64 = lossy
            .iter()
            .map(|b| b.coefficients.te.norm_sqr().max(b.coefficients.tm.norm_sqr()))
            .product();
        assert!(g > 0.0 && g <= bound, "{g} vs {bound}");
    }
}
