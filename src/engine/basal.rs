//! Friction of the glass plate on the grains (docs/model.md), applied at each
//! half kick of velocity Verlet. It acts on translation, and with the
//! `plate_torque` variants on spin too (the same rule in one dimension, or
//! its static part alone).

use super::variants::StaticFriction;

/// Plate friction of one grain species: the decelerations μ g [m/s²].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BasalFriction {
    /// μ_d g [m/s²]: deceleration while sliding.
    pub dynamic_decel: f64,
    /// μ_s g [m/s²]: the largest contact force per unit mass the plate holds.
    pub static_decel: f64,
    /// v′ [m/s]: at or below this speed the static regime applies.
    pub v_threshold: f64,
    /// What the static regime does (`hold` or `reset`).
    pub rule: StaticFriction,
}

/// Outcome of one half kick for a grain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kicked {
    /// New velocity x [m/s].
    pub vx: f64,
    /// New velocity y [m/s].
    pub vy: f64,
    /// The plate holds the grain: u = 0 and it does not move this step.
    pub held: bool,
}

/// One half kick of length `h` [s] of a grain with velocity (vx, vy) [m/s]
/// under the contact force per unit mass (ax, ay) [m/s²], with plate friction.
///
/// Sliding (v > v′): the friction μ_d g acts against u first and may bring
/// the grain to rest but never reverses it (then the static rule applies with
/// the same contact force); the contact force is added after. Static regime
/// (v ≤ v′): if |F_c| ≤ μ_s m g the plate holds the grain (u = 0), otherwise
/// it accelerates with F_c − μ_s m g F_c/|F_c|.
///
/// With the `reset` rule see [`reset_kick`] instead.
#[inline(always)]
pub fn half_kick(b: &BasalFriction, vx: f64, vy: f64, ax: f64, ay: f64, h: f64) -> Kicked {
    if b.rule == StaticFriction::Reset {
        return reset_kick(b, vx, vy, ax, ay, h);
    }
    let speed2 = vx * vx + vy * vy;
    if speed2 > b.v_threshold * b.v_threshold {
        let speed = speed2.sqrt();
        let slowed = speed - b.dynamic_decel * h;
        if slowed > 0.0 {
            let scale = slowed / speed;
            return Kicked {
                vx: vx * scale + ax * h,
                vy: vy * scale + ay * h,
                held: false,
            };
        }
        return static_regime(b, 0.0, 0.0, ax, ay, h);
    }
    static_regime(b, vx, vy, ax, ay, h)
}

/// The `reset` reading of the static regime: the velocity is updated first
/// (sliding, v > v′: μ_d g against u, never reversing it, then the contact
/// force; v ≤ v′: the contact force alone, since at rest u/|u| has no
/// direction), then a grain whose new speed is at or below v′ is set to rest
/// whatever the force. So a grain at rest leaves it only when one half kick
/// carries it past v′: |F_c| > m v′ / h = 2 m v′ / Δt, and μ_s plays no part.
#[inline(always)]
fn reset_kick(b: &BasalFriction, vx: f64, vy: f64, ax: f64, ay: f64, h: f64) -> Kicked {
    let v2 = b.v_threshold * b.v_threshold;
    let speed2 = vx * vx + vy * vy;
    let (ux, uy) = if speed2 > v2 {
        let speed = speed2.sqrt();
        let slowed = (speed - b.dynamic_decel * h).max(0.0);
        let scale = slowed / speed;
        (vx * scale + ax * h, vy * scale + ay * h)
    } else {
        (vx + ax * h, vy + ay * h)
    };
    if ux * ux + uy * uy <= v2 {
        return Kicked {
            vx: 0.0,
            vy: 0.0,
            held: true,
        };
    }
    Kicked {
        vx: ux,
        vy: uy,
        held: false,
    }
}

#[inline(always)]
fn static_regime(b: &BasalFriction, vx: f64, vy: f64, ax: f64, ay: f64, h: f64) -> Kicked {
    let a2 = ax * ax + ay * ay;
    if a2 <= b.static_decel * b.static_decel {
        return Kicked {
            vx: 0.0,
            vy: 0.0,
            held: true,
        };
    }
    let keep = 1.0 - b.static_decel / a2.sqrt();
    Kicked {
        vx: vx + ax * keep * h,
        vy: vy + ay * keep * h,
        held: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const B: BasalFriction = BasalFriction {
        dynamic_decel: 0.4 * 9.81,
        static_decel: 0.7 * 9.81,
        v_threshold: 5e-4,
        rule: StaticFriction::Hold,
    };
    const R: BasalFriction = BasalFriction {
        rule: StaticFriction::Reset,
        ..B
    };

    #[test]
    fn sliding_never_reverses() {
        let k = half_kick(&B, 1e-3, 0.0, 0.0, 0.0, 1.0);
        assert_eq!((k.vx, k.vy, k.held), (0.0, 0.0, true));
    }

    #[test]
    fn static_regime_holds_below_the_threshold_force() {
        let k = half_kick(&B, 1e-4, 0.0, 0.69 * 9.81, 0.0, 1e-3);
        assert!(k.held && k.vx == 0.0);
        let k = half_kick(&B, 0.0, 0.0, 0.0, 0.8 * 9.81, 1e-3);
        assert!(!k.held);
        assert!((k.vy - 0.1 * 9.81 * 1e-3).abs() < 1e-15);
    }

    #[test]
    fn reset_rests_whatever_the_force_until_one_half_kick_passes_v_threshold() {
        let h = 1e-5;
        // Far above μ_s g, but h a = 0.9 v′: set to rest.
        let a = 0.9 * 5e-4 / h;
        assert!(a > 0.7 * 9.81);
        let k = half_kick(&R, 0.0, 0.0, a, 0.0, h);
        assert!(k.held && k.vx == 0.0 && k.vy == 0.0);
        let a = 1.1 * 5e-4 / h;
        let k = half_kick(&R, 0.0, 0.0, 0.0, a, h);
        assert!(!k.held && k.vy == a * h);
        // A sliding grain slowed to v′ or below rests.
        let k = half_kick(&R, 6e-4, 0.0, 0.0, 0.0, 1e-3 / (0.4 * 9.81) * 0.2);
        assert!(k.held);
    }
}
