//! Trace of the true plant state, written as CSV for reports and for tests that judge
//! tracking by the truth rather than by the sensors.

use std::io::{self, Write};

use sheetpiler_core::per_joint::PerJoint;

/// The true state at one instant (per-joint values boom, arm, piler/tilt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRecord {
    /// Simulated time.
    pub time_s: f64,
    /// Joint angles φ1, φ2, φ3.
    pub phi_rad: PerJoint<f64>,
    /// Joint rates.
    pub phi_dot_rad_per_s: PerJoint<f64>,
    /// Pile normal θ = φ1+φ2+φ3.
    pub theta_rad: f64,
    /// Piston positions from retracted: boom, arm, tilt.
    pub cylinder_m: PerJoint<f64>,
    /// Cap side pressures.
    pub p_cap_pa: PerJoint<f64>,
    /// Rod side pressures.
    pub p_rod_pa: PerJoint<f64>,
    /// Supply pressure.
    pub p_supply_pa: f64,
    /// Boom end P.
    pub p_m: [f64; 2],
    /// Pile tip.
    pub tip_m: [f64; 2],
    /// Toe depth below the ground surface (negative above).
    pub depth_m: f64,
    /// Coil currents flowing.
    pub valve_current_ma: PerJoint<f64>,
    /// Normalised spool positions.
    pub spool: PerJoint<f64>,
    /// The pile's grip (clamp) point in the world frame: the point the tracking bounds are
    /// about.
    pub grip_m: [f64; 2],
}

/// Column names, in the order [`TraceWriter`] writes them.
pub const CSV_HEADER: &str = "time_s,phi1_rad,phi2_rad,phi3_rad,phi1_dot_rad_per_s,phi2_dot_rad_per_s,phi3_dot_rad_per_s,theta_rad,boom_cyl_m,arm_cyl_m,tilt_cyl_m,boom_p_cap_pa,arm_p_cap_pa,tilt_p_cap_pa,boom_p_rod_pa,arm_p_rod_pa,tilt_p_rod_pa,p_supply_pa,p_x_m,p_y_m,tip_x_m,tip_y_m,depth_m,boom_current_ma,arm_current_ma,tilt_current_ma,boom_spool,arm_spool,tilt_spool,grip_x_m,grip_y_m";

impl TraceRecord {
    /// The values in [`CSV_HEADER`] order.
    pub fn values(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(31);
        v.push(self.time_s);
        v.extend(self.phi_rad);
        v.extend(self.phi_dot_rad_per_s);
        v.push(self.theta_rad);
        v.extend(self.cylinder_m);
        v.extend(self.p_cap_pa);
        v.extend(self.p_rod_pa);
        v.push(self.p_supply_pa);
        v.extend(self.p_m);
        v.extend(self.tip_m);
        v.push(self.depth_m);
        v.extend(self.valve_current_ma);
        v.extend(self.spool);
        v.extend(self.grip_m);
        v
    }
}

/// CSV writer of [`TraceRecord`]s to any byte sink; numbers use Rust's shortest
/// round-trip formatting, so equal states give equal text.
#[derive(Debug)]
pub struct TraceWriter<W: Write> {
    out: W,
}

impl<W: Write> TraceWriter<W> {
    /// Writes the header line and returns the writer.
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{CSV_HEADER}")?;
        Ok(Self { out })
    }

    /// Writes one record as a line.
    pub fn write(&mut self, r: &TraceRecord) -> io::Result<()> {
        let mut first = true;
        for v in r.values() {
            if !first {
                self.out.write_all(b",")?;
            }
            first = false;
            write!(self.out, "{v}")?;
        }
        self.out.write_all(b"\n")
    }

    /// Flushes and returns the sink.
    pub fn into_inner(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_values_agree() {
        let r = TraceRecord {
            time_s: 0.5,
            phi_rad: [1.0, -1.5, 0.7].into(),
            phi_dot_rad_per_s: [0.0; 3].into(),
            theta_rad: 0.2,
            cylinder_m: [1.0, 0.5, 0.25].into(),
            p_cap_pa: [1e7; 3].into(),
            p_rod_pa: [2e6; 3].into(),
            p_supply_pa: 3.2e7,
            p_m: [5.5, 2.5],
            tip_m: [5.6, -2.3],
            depth_m: 0.3,
            valve_current_ma: [0.0; 3].into(),
            spool: [0.0; 3].into(),
            grip_m: [5.4, 1.2],
        };
        let mut w = TraceWriter::new(Vec::new()).unwrap();
        w.write(&r).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2);
        let names = lines[0].split(',').count();
        let vals: Vec<f64> = lines[1].split(',').map(|s| s.parse().unwrap()).collect();
        assert_eq!(names, vals.len());
        assert_eq!(vals, r.values());
        assert_eq!(vals[22].to_bits(), 0.3_f64.to_bits());
    }
}
