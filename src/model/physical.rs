//! Physical tables of the seed and the conversions to the dimensionless parameters.
//!
//! Eq. 3.1 and 4.8 define the dimensionless groups; tables 3.2, 3.3, 4.3 and 5.1 give the
//! physical values. The road intensity follows eq. 3.5, d = 2 pi G_r V / (omega_0 R^2), with the
//! seed's road classes (class C: G_r = 64/(2 pi)^2 1e-6 m·cycle, x4 per class, so class F is
//! 4096/(2 pi)^2 1e-6). Electrical damping from a load resistance is eq. 4.4 made
//! dimensionless by eq. 3.1; its largest value is reached with no load, xi_e,max (ch. 3.4).

use std::f64::consts::PI;

/// Standard gravity used in the road-handling index (eq. 3.35), m/s^2.
pub const GRAVITY: f64 = 9.81;

/// A physical parameter table of the seed. Fields the table does not give are `None`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalTable {
    pub name: &'static str,
    /// Sprung (or suspended) mass M_s, kg.
    pub sprung_mass: f64,
    /// Unsprung mass M_us, kg.
    pub unsprung_mass: Option<f64>,
    /// Tire stiffness k_t, N/m.
    pub tire_stiffness: Option<f64>,
    /// Suspension stiffness k_s, N/m.
    pub suspension_stiffness: Option<f64>,
    /// Characteristic frequency omega_0, rad/s, where the table gives it directly (table 4.3).
    pub omega_0: Option<f64>,
    /// Carrier radius R_p, m.
    pub carrier_radius: Option<f64>,
    /// Pendulum mass m, kg.
    pub pendulum_mass: Option<f64>,
    /// Mechanical damping c_m, N s/m.
    pub mechanical_damping: Option<f64>,
    /// Effective ball-screw radius R = lead / (2 pi), m.
    pub screw_radius: f64,
    /// Generator torque constant kappa, N m/A.
    pub torque_constant: f64,
    /// Generator internal resistance R_int, ohm.
    pub internal_resistance: f64,
    /// Gearbox ratio n_g.
    pub gear_ratio: f64,
    /// Generator rotor inertia J_g, kg m^2.
    pub generator_inertia: Option<f64>,
}

/// Table 3.2 (ch. 3 base case, class C road). n_g = 3.8 from the text of ch. 3.3.
///
/// Caution: with R_p = 0.05 m this table gives mu_r = 0.0987, not table 3.1's 0.1521; the
/// 0.1521 follows from R_p = 0.062 m (table 3.3). Use table 3.1's dimensionless values for the
/// ch. 3 base case and this table only for d, xi_e,max, watts and the road-handling index.
pub const TABLE_3_2: PhysicalTable = PhysicalTable {
    name: "table-3.2",
    sprung_mass: 374.0,
    unsprung_mass: Some(52.36),
    tire_stiffness: Some(248_085.0),
    suspension_stiffness: Some(90_963.0),
    omega_0: None,
    carrier_radius: Some(0.05),
    pendulum_mass: Some(3.74),
    mechanical_damping: Some(233.74),
    screw_radius: 0.1 / (2.0 * PI),
    torque_constant: 0.207,
    internal_resistance: 1.06,
    gear_ratio: 3.8,
    generator_inertia: None,
};

/// Table 3.3 (ch. 3.4, class F road): stiffer springs so that d < 0.9 at 5 m/s.
pub const TABLE_3_3: PhysicalTable = PhysicalTable {
    name: "table-3.3",
    tire_stiffness: Some(300_263.0),
    suspension_stiffness: Some(110_095.0),
    carrier_radius: Some(0.062),
    mechanical_damping: Some(256.67),
    ..TABLE_3_2
};

/// Table 4.3 (ch. 4 experimental prototype): omega_0 = 12.26 Hz, n_g = 5.2 (ch. 4.2.3).
pub const TABLE_4_3: PhysicalTable = PhysicalTable {
    name: "table-4.3",
    sprung_mass: 9.39,
    unsprung_mass: None,
    tire_stiffness: None,
    suspension_stiffness: None,
    omega_0: Some(12.26 * 2.0 * PI),
    carrier_radius: None,
    pendulum_mass: None,
    mechanical_damping: None,
    screw_radius: 0.03 / (2.0 * PI),
    torque_constant: 0.0168,
    internal_resistance: 3.17,
    gear_ratio: 5.2,
    generator_inertia: None,
};

/// Table 5.1 (ch. 5 full-scale prototype). The table gives no gear ratio; n_g = 3.8 is the
/// value for which J_g n_g^2/(M_s R^2) equals table 5.3's mu_g = 0.065 (it gives 0.0655) and
/// xi_e,max = 0.56, "only very slightly higher than 0.5" as ch. 5.3 says.
pub const TABLE_5_1: PhysicalTable = PhysicalTable {
    name: "table-5.1",
    sprung_mass: 324.0,
    unsprung_mass: Some(50.0),
    tire_stiffness: Some(300_263.0),
    suspension_stiffness: Some(110_095.0),
    omega_0: None,
    carrier_radius: Some(0.072),
    pendulum_mass: Some(3.48),
    mechanical_damping: None,
    screw_radius: 0.06 / (2.0 * PI),
    torque_constant: 0.245,
    internal_resistance: 1.41,
    gear_ratio: 3.8,
    generator_inertia: Some(1340e-7),
};

pub const TABLES: &[PhysicalTable] = &[TABLE_3_2, TABLE_3_3, TABLE_4_3, TABLE_5_1];

/// Look a table up by name (`table-3.2`, `table-3.3`, `table-4.3`, `table-5.1`).
pub fn table(name: &str) -> Option<PhysicalTable> {
    TABLES.iter().copied().find(|t| t.name == name)
}

/// Road class letters A–H in the seed's convention (ISO 8608 with the seed's factor).
pub const ROAD_CLASSES: &str = "ABCDEFGH";

/// Road roughness coefficient G_r in m·cycle for a road class letter (ch. 3.3, 3.4.1).
pub fn road_roughness(class: char) -> Option<f64> {
    let index = ROAD_CLASSES.find(class.to_ascii_uppercase())? as i32;
    // Class C (index 2) is 64 / (2 pi)^2 1e-6, and each class is four times the one before.
    Some(64.0 * 4f64.powi(index - 2) / (2.0 * PI).powi(2) * 1e-6)
}

impl PhysicalTable {
    /// omega_0 = sqrt(k_s / M_s) (eq. 3.1), or the table's own value.
    pub fn omega_0(&self) -> f64 {
        match (self.omega_0, self.suspension_stiffness) {
            (Some(w), _) => w,
            (None, Some(k_s)) => (k_s / self.sprung_mass).sqrt(),
            (None, None) => f64::NAN,
        }
    }

    /// M_s R^2, the rotational inertia scale of eq. 3.1.
    fn inertia_scale(&self) -> f64 {
        self.sprung_mass * self.screw_radius.powi(2)
    }

    /// u = M_us / M_s (eq. 3.1).
    pub fn u(&self) -> Option<f64> {
        Some(self.unsprung_mass? / self.sprung_mass)
    }

    /// v = omega_t / omega_0 with omega_t = sqrt(k_t / M_us) (eq. 3.1).
    pub fn v(&self) -> Option<f64> {
        Some((self.tire_stiffness? / self.unsprung_mass?).sqrt() / self.omega_0())
    }

    /// xi = c_m / (2 M_s omega_0) (eq. 3.1).
    pub fn xi(&self) -> Option<f64> {
        Some(self.mechanical_damping? / (2.0 * self.sprung_mass * self.omega_0()))
    }

    /// mu_r = m R_p^2 / (M_s R^2) (eq. 3.1).
    pub fn mu_r(&self) -> Option<f64> {
        Some(self.pendulum_mass? * self.carrier_radius?.powi(2) / self.inertia_scale())
    }

    /// mu_g = J_g n_g^2 / (M_s R^2) (eq. 3.1).
    pub fn mu_g(&self) -> Option<f64> {
        Some(self.generator_inertia? * self.gear_ratio.powi(2) / self.inertia_scale())
    }

    /// Road intensity d = 2 pi G_r V / (omega_0 R^2) (eq. 3.5), V in m/s.
    pub fn road_intensity(&self, road_roughness: f64, speed: f64) -> f64 {
        2.0 * PI * road_roughness * speed / (self.omega_0() * self.screw_radius.powi(2))
    }

    /// Electrical damping coefficient c_e = kappa^2 n_g^2 / (R_int + R_l) (eq. 4.4), N m s.
    fn electrical_coefficient(&self, load_resistance: f64) -> f64 {
        (self.torque_constant * self.gear_ratio).powi(2) / (self.internal_resistance + load_resistance)
    }

    /// xi_e = c_e / (2 M_s R^2 omega_0) for a load resistance R_l in ohm (eq. 3.1, 4.4).
    pub fn xi_e_from_load(&self, load_resistance: f64) -> f64 {
        self.electrical_coefficient(load_resistance) / (2.0 * self.inertia_scale() * self.omega_0())
    }

    /// xi_e,max = kappa^2 n_g^2 / (2 M_s omega_0 R^2 R_int): xi_e with no load (ch. 3.4.1).
    pub fn xi_e_max(&self) -> f64 {
        self.xi_e_from_load(0.0)
    }

    /// Watts from a dimensionless power: P = 2 M_s omega_0^3 R^2 P_hat (eq. 3.41).
    pub fn watts(&self, power: f64) -> f64 {
        2.0 * self.inertia_scale() * self.omega_0().powi(3) * power
    }

    /// The road-handling index (eq. 3.35) from the RMS dimensionless tire deflection
    /// psi_us - Psi_r: k_t R rms / ((M_s + M_us) g).
    pub fn road_handling_index(&self, tire_deflection_rms: f64) -> Option<f64> {
        let total = self.sprung_mass + self.unsprung_mass?;
        Some(self.tire_stiffness? * self.screw_radius * tire_deflection_rms / (total * GRAVITY))
    }

    /// The sprung-mass acceleration in m/s^2 from a dimensionless one: R omega_0^2 a.
    pub fn acceleration(&self, dimensionless: f64) -> f64 {
        self.screw_radius * self.omega_0().powi(2) * dimensionless
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(c: char) -> f64 {
        road_roughness(c).unwrap()
    }

    #[test]
    fn road_intensity_matches_tables_3_1_3_3_and_5_1() {
        // Table 3.1/3.2: class C at V = 31.3 m/s gives d = 0.0806.
        let d = TABLE_3_2.road_intensity(class('C'), 31.3);
        assert!((d - 0.0806).abs() < 5e-4, "d = {d}");
        // Ch. 3.4: class F at 5 m/s with table 3.3 gives d ~ 0.75 (< 0.9).
        let d = TABLE_3_3.road_intensity(class('F'), 5.0);
        assert!((d - 0.75).abs() < 0.01 && d < 0.9, "d = {d}");
        // Ch. 5.3: class F at 5 m/s with table 5.1 gives d = 1.94.
        let d = TABLE_5_1.road_intensity(class('F'), 5.0);
        assert!((d - 1.94).abs() < 0.01, "d = {d}");
        assert!((class('F') / class('C') - 64.0).abs() < 1e-12);
        assert!(road_roughness('Z').is_none());
    }

    #[test]
    fn xi_e_max_matches_table_3_3() {
        let xi_e_max = TABLE_3_3.xi_e_max();
        assert!((xi_e_max - 0.1791).abs() < 5e-4, "xi_e,max = {xi_e_max}");
    }

    #[test]
    fn table_3_3_reproduces_table_3_1_dimensionless_values() {
        let t = TABLE_3_3;
        assert!((t.u().unwrap() - 0.14).abs() < 1e-3);
        assert!((t.v().unwrap() - 4.4137).abs() < 1e-3);
        assert!((t.xi().unwrap() - 0.02).abs() < 1e-4);
        assert!((t.mu_r().unwrap() - 0.1521).abs() < 1e-3);
        // Table 3.2's R_p = 0.05 m does not give table 3.1's mu_r (see the note on TABLE_3_2).
        assert!((TABLE_3_2.mu_r().unwrap() - 0.0987).abs() < 1e-3);
        // Table 5.1 with n_g = 3.8 gives table 5.3's mu_g = 0.065 to two digits.
        assert!((TABLE_5_1.mu_g().unwrap() - 0.065).abs() < 1e-3);
    }
}
