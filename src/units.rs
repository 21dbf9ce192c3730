//! Froude scaling (docs/physics.md section 1): with length ratio L and density ratio r between two
//! scales, time and period scale by L^0.5, velocity L^0.5, frequency L^-0.5, mass and force
//! L^3 r, moment L^4 r, yaw inertia L^5 r.

/// Conversion from one scale to another.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Froude {
    /// Length ratio target / source.
    pub length: f64,
    /// Water density ratio target / source.
    pub density: f64,
}

impl Froude {
    pub const IDENTITY: Froude = Froude {
        length: 1.0,
        density: 1.0,
    };

    /// The conversion back (target to source).
    pub fn inverse(&self) -> Froude {
        Froude {
            length: 1.0 / self.length,
            density: 1.0 / self.density,
        }
    }

    /// A quantity of dimension L^a (Froude: every SI unit reduces to powers of length at
    /// constant g) and mass^m: value * L^a * r^m.
    pub fn scale(&self, value: f64, length_power: f64, mass_power: f64) -> f64 {
        value * self.length.powf(length_power) * self.density.powf(mass_power)
    }
    pub fn length(&self, v: f64) -> f64 {
        self.scale(v, 1.0, 0.0)
    }
    pub fn area(&self, v: f64) -> f64 {
        self.scale(v, 2.0, 0.0)
    }
    pub fn time(&self, v: f64) -> f64 {
        self.scale(v, 0.5, 0.0)
    }
    pub fn velocity(&self, v: f64) -> f64 {
        self.scale(v, 0.5, 0.0)
    }
    pub fn mass(&self, v: f64) -> f64 {
        self.scale(v, 3.0, 1.0)
    }
    pub fn force(&self, v: f64) -> f64 {
        self.scale(v, 3.0, 1.0)
    }
    pub fn moment(&self, v: f64) -> f64 {
        self.scale(v, 4.0, 1.0)
    }
}

/// The scale of measured data against a campaign: lambda and g of the campaign, and the
/// density ratio for forces stated in kN at full scale (`study::calibrate::measured`).
#[derive(Clone, Copy, Debug)]
pub struct DataScale {
    pub lambda: f64,
    pub g: f64,
    /// rho_full / rho_model, for kN at full scale (dpmc's convention).
    pub density_ratio: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_scale_factors() {
        // docs/physics.md section 1: at 1:40, time x6.325, force x64,000 (x65,600 with 1025/1000).
        let f = Froude {
            length: 40.0,
            density: 1.025,
        };
        assert!((f.time(1.0) - 6.3246).abs() < 1e-3);
        assert!((f.force(1.0) / 65_600.0 - 1.0).abs() < 1e-9);
        // The paper's check: 29.26 N model scale -> 191 t with no density ratio.
        let tonnes = Froude {
            length: 40.0,
            density: 1.0,
        }
        .force(29.26)
            / (1000.0 * 9.808);
        assert!((tonnes - 191.0).abs() < 0.5, "{tonnes}");
    }
}
