//! Plane strain against the 3-D laboratory (docs/reference/physics.md §6).
//!
//! The model is a plane-strain slice (εzz = 0); laboratory E, ν, K, Ku, Ks, α and B were
//! measured on 3-D specimens. For an isotropic elastic solid the two are related exactly:
//! - uniaxial in-plane test: E = E′(1 − ν²), ν = ν′/(1 + ν′);
//! - equal in-plane stresses: K₂ = K + G/3, so K = K₂ − G/3 with G the (basis-free) shear
//!   modulus of the same body: the drained frame's for K and Ku (an isotropic poroelastic
//!   solid shears undrained as drained), the grains' for Ks;
//! - Biot's α = 1 − K/Ks on either basis;
//! - Skempton's B from the converted moduli (docs/reference/physics.md §6): what the plane-strain
//!   undrained test measures of the fluid is its storage at fixed strain,
//!   S = 1/M₂ − α₂/Ks₂ with Biot's modulus M₂ = (Ku₂ − K₂)/α₂², that is φ·(1/Kf − 1/Kφ) (φ
//!   the porosity, Kφ the pore space's unjacketed modulus): the fluid's and the pores' own
//!   compliance, taken as the same on both bases. With 1/M = S + α/Ks the 3-D B = αM/Ku and
//!   Ku = K + α²M (Gassmann for Kφ = Ks). B ≤ 1 exactly when S ≥ 0, the pores at least as
//!   stiff as the fluid: on both bases the same condition.
//!
//! A cracked frame is only approximately isotropic: the converted values are the
//! isotropic-equivalent ones, exact for a uniform-mineral assembly (tests/elastic.rs).

/// 3-D Young's modulus and Poisson's ratio of a plane-strain E′ and ν′.
pub fn young_poisson(e_plane: f64, nu_plane: f64) -> (f64, f64) {
    let nu = nu_plane / (1.0 + nu_plane);
    (e_plane * (1.0 - nu * nu), nu)
}

/// 3-D bulk modulus of a plane-strain (areal) bulk modulus K₂ and the shear modulus G.
pub fn bulk(k_plane: f64, shear: f64) -> f64 {
    k_plane - shear / 3.0
}

/// Plane-strain moduli of the three hydrostatic tests (Pa): drained K₂, undrained Ku₂,
/// unjacketed Ks₂.
#[derive(Clone, Copy, Debug)]
pub struct PlaneModuli {
    pub drained: f64,
    pub undrained: f64,
    pub unjacketed: f64,
}

impl PlaneModuli {
    /// The fluid's storage at fixed strain, S = 1/M₂ − α₂/Ks₂ (1/Pa).
    pub fn storage(&self) -> f64 {
        let alpha = 1.0 - self.drained / self.unjacketed;
        alpha * alpha / (self.undrained - self.drained) - alpha / self.unjacketed
    }
}

/// 3-D Skempton's B of the fluid storage `storage` (from [`PlaneModuli::storage`]) in a frame of
/// 3-D drained modulus `k` on grains of 3-D modulus `ks`.
pub fn skempton(storage: f64, k: f64, ks: f64) -> f64 {
    let alpha = 1.0 - k / ks;
    let m = 1.0 / (storage + alpha / ks);
    alpha * m / (k + alpha * alpha * m)
}

/// Shear modulus of an isotropic solid of Young's modulus `young` and Poisson's ratio `nu`.
pub fn shear_modulus(young: f64, nu: f64) -> f64 {
    young / (2.0 * (1.0 + nu))
}

/// Voigt–Reuss–Hill average of `values` weighted by `weights` (the grains' areas).
pub fn hill_average(values: impl IntoIterator<Item = (f64, f64)>) -> f64 {
    let (mut w, mut voigt, mut reuss) = (0.0, 0.0, 0.0);
    for (weight, v) in values {
        w += weight;
        voigt += weight * v;
        reuss += weight / v;
    }
    0.5 * (voigt / w + w / reuss)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ldb_on_both_bases() {
        // docs/reference/physics.md §6: E = 69 GPa, ν = 0.26 reads E′ = 74.0 GPa, ν′ = 0.351.
        let (e_plane, nu_plane): (f64, f64) = (69.0 / (1.0 - 0.26 * 0.26), 0.26 / (1.0 - 0.26));
        assert!((e_plane - 74.0).abs() < 0.05 && (nu_plane - 0.351).abs() < 5e-4);
        let (e, nu) = young_poisson(e_plane, nu_plane);
        assert!((e - 69.0).abs() < 1e-12 && (nu - 0.26).abs() < 1e-15);
    }

    #[test]
    fn plane_bulk_modulus_of_an_isotropic_solid() {
        // K₂ = λ + G of the plane-strain stiffness gives back K = λ + 2G/3.
        let (e, nu) = (69e9, 0.26);
        let g = shear_modulus(e, nu);
        let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let k = e / (3.0 * (1.0 - 2.0 * nu));
        assert!((bulk(lambda + g, g) / k - 1.0).abs() < 1e-12);
    }

    #[test]
    fn skempton_is_gassmanns_and_at_most_one() {
        // Gassmann with Kφ = Ks: 1/M = φ/Kf + (α − φ)/Ks, B = αM/(K + α²M).
        let (k, ks, kf, phi) = (15e9, 50e9, 2.2e9, 0.005);
        let alpha = 1.0 - k / ks;
        let m = 1.0 / (phi / kf + (alpha - phi) / ks);
        let b = alpha * m / (k + alpha * alpha * m);
        let storage = phi * (1.0 / kf - 1.0 / ks);
        assert!((skempton(storage, k, ks) / b - 1.0).abs() < 1e-12);
        // The plane moduli of such a solid give back its storage.
        let plane = PlaneModuli {
            drained: k,
            undrained: k + alpha * alpha * m,
            unjacketed: ks,
        };
        assert!((plane.storage() / storage - 1.0).abs() < 1e-9);
        // No storage beyond the solid's (an incompressible fluid): B = 1.
        assert!((skempton(0.0, k, ks) - 1.0).abs() < 1e-12);
        assert!(skempton(1e-13, k, ks) < 1.0);
    }

    #[test]
    fn hill_average_of_one_value_is_that_value() {
        assert!((hill_average([(1.0, 30e9), (3.0, 30e9)]) - 30e9).abs() < 1e-3);
        let h = hill_average([(1.0, 10.0), (1.0, 40.0)]);
        assert!(h > 16.0 && h < 25.0, "{h}");
    }
}
