//! Properties from recordings, by the definitions a rock laboratory uses.
//!
//! - E and ν: least-squares slopes of σa–εa and εl–εa over the pre-peak samples with 40–60 %
//!   of the peak stress (the ISRM "average modulus of the linear part"): the plane-strain E′
//!   and ν′ of the slice, converted to 3-D by [`basis`].
//! - Peak (UCS): the largest axial stress; in the UCS test, the largest before the specimen
//!   fails (see `lab::ucs`).
//! - CI: axial stress at the onset of tensile cracking, taken as the formation of the k-th
//!   tensile crack before peak, k = max(3, 5 % of the tensile cracks at peak): the count has
//!   then left its low initial plateau, and stray early cracks do not count as onset.
//! - CD: axial stress at the reversal of the volumetric strain (its maximum before peak).

pub mod basis;

use crate::lab::loading::{Record, Sample};
use crate::model::contact_law::CrackMode;
use serde::Serialize;

/// Fraction of the tensile cracks at peak whose formation marks crack initiation.
const CI_FRACTION: f64 = 0.05;

/// Slope and intercept of the least-squares line through (x, y); None with < 2 distinct x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len() as f64;
    if x.len() < 2 {
        return None;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

/// Properties of a platen compression test (Pa, dimensionless ν). NaN where undefined.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CompressionProperties {
    pub peak: f64,
    pub young: f64,
    pub poisson: f64,
    pub ci: f64,
    pub cd: f64,
    /// Axial strain at peak.
    pub peak_strain: f64,
}

pub fn compression_properties(record: &Record) -> CompressionProperties {
    let pre: &[Sample] = &record.samples[..=record.peak];
    let peak = record.peak_sample();
    // Measured from the start of axial loading (σ3 in a biaxial test).
    let base = pre.first().map_or(0.0, |s| s.axial_stress);
    let range = |s: &Sample| {
        let r = (s.axial_stress - base) / (peak.axial_stress - base);
        (0.4..=0.6).contains(&r)
    };
    let lin: Vec<&Sample> = pre.iter().filter(|s| range(s)).collect();
    let ea: Vec<f64> = lin.iter().map(|s| s.axial_strain).collect();
    let sa: Vec<f64> = lin.iter().map(|s| s.axial_stress).collect();
    let el: Vec<f64> = lin.iter().map(|s| s.lateral_strain).collect();
    let young = linear_fit(&ea, &sa).map_or(f64::NAN, |f| f.0);
    let poisson = linear_fit(&ea, &el).map_or(f64::NAN, |f| -f.0);

    let tensile_at_peak = peak.tensile_cracks;
    let k = 3usize.max((CI_FRACTION * tensile_at_peak as f64).ceil() as usize);
    let ci = record
        .cracks
        .iter()
        .filter(|c| c.mode == CrackMode::Tensile && c.step <= peak.step)
        .nth(k - 1)
        .map_or(f64::NAN, |c| c.axial_stress);
    let cd = pre
        .iter()
        .max_by(|a, b| a.volumetric_strain.total_cmp(&b.volumetric_strain))
        .map_or(f64::NAN, |s| s.axial_stress);
    CompressionProperties {
        peak: peak.axial_stress,
        young,
        poisson,
        ci,
        cd,
        peak_strain: peak.axial_strain,
    }
}

/// Linear strength envelope σ1 = σc + q·σ3 with its Mohr–Coulomb equivalents.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Envelope {
    pub sigma_c: f64,
    pub q: f64,
    pub cohesion: f64,
    pub friction_deg: f64,
}

/// Fits the envelope through (σ3, σ1 at peak) points; None with fewer than two σ3.
pub fn envelope(points: &[(f64, f64)]) -> Option<Envelope> {
    let s3: Vec<f64> = points.iter().map(|p| p.0).collect();
    let s1: Vec<f64> = points.iter().map(|p| p.1).collect();
    let (q, sigma_c) = linear_fit(&s3, &s1)?;
    let sin_phi = ((q - 1.0) / (q + 1.0)).clamp(-1.0, 1.0);
    let phi = sin_phi.asin();
    Some(Envelope {
        sigma_c,
        q,
        cohesion: sigma_c * (1.0 - sin_phi) / (2.0 * phi.cos()),
        friction_deg: phi.to_degrees(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_of_mohr_coulomb_points() {
        // c = 30 MPa, φ = 59°: σ1 = 2c√Nφ + Nφ σ3.
        let phi = 59f64.to_radians();
        let n = (1.0 + phi.sin()) / (1.0 - phi.sin());
        let pts: Vec<(f64, f64)> = [0.0, 5.0, 10.0, 20.0]
            .iter()
            .map(|&s3| (s3, 2.0 * 30.0 * n.sqrt() + n * s3))
            .collect();
        let e = envelope(&pts).unwrap();
        assert!((e.friction_deg - 59.0).abs() < 1e-9);
        assert!((e.cohesion - 30.0).abs() < 1e-9);
        assert!((e.q - n).abs() < 1e-9);
    }
}
