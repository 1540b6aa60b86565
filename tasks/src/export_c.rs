//! [`TaskC`]: a task's behaviors and feasibility as C99, from [`crate::Task::export_c`], for the
//! policy that `engram export --c` writes for a robot's microcontroller.
//!
//! The exporter writes `header` into the weights header and `source` into the policy's one
//! translation unit, after including `<stdint.h>`, `<string.h>` and `engram_policy.h` (which
//! defines `ENGRAM_N_SENSORS`, `ENGRAM_N_ACTIONS`, `engram_pose` and `engram_policy_motor`). The source
//! defines exactly these functions (and any `static` helpers and state it needs, every name
//! starting with `engram_task_` or `ENGRAM_TASK_`):
//!
//! ```c
//! /* Episode start: Controller::begin_episode. */
//! static void engram_task_reset(void);
//! /* A frame's sensors (ENGRAM_N_SENSORS values) and odometry: Controller::observe. */
//! static void engram_task_observe(const float *sensors, const engram_pose *pose);
//! /* The feasibility mask now: Controller::feasible. */
//! static uint32_t engram_task_feasible(void);
//! /* At an event, with ENGRAM_N_ACTIONS values: Controller::decide; the behavior running. */
//! static uint32_t engram_task_decide(const float *values);
//! /* This frame's wheel command: Controller::command (left, right, behavior, feasible). */
//! static void engram_task_command(engram_policy_motor *out);
//! ```
//!
//! Rules as for a learner's export: C99, no allocation, no I/O, state in `static` variables,
//! `<math.h>` only for the functions `libm` names; the same operations in the same order as
//! the Rust controller (`double` where it computes in `f64`), so every frame gives the Rust
//! command.

/// A task's controller as C99 (see the module docs for the contract).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TaskC {
    /// `#define`s and `static const` tables.
    pub header: String,
    /// The five `engram_task_*` functions and their helpers.
    pub source: String,
    /// The `<math.h>` functions `source` calls (e.g. `sqrt`); empty: none.
    pub libm: Vec<String>,
    /// Where the C may differ from the Rust controller, one line each; empty: bit for bit.
    pub notes: Vec<String>,
}

/// `x` as a C `float` literal that parses to the same bits.
pub fn c_float(x: f32) -> String {
    let s = format!("{x:e}");
    let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
    if mantissa.contains('.') {
        format!("{mantissa}e{exponent}f")
    } else {
        format!("{mantissa}.0e{exponent}f")
    }
}

/// `x` as a C `double` literal that parses to the same bits.
pub fn c_double(x: f64) -> String {
    let s = format!("{x:e}");
    let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
    if mantissa.contains('.') {
        format!("{mantissa}e{exponent}")
    } else {
        format!("{mantissa}.0e{exponent}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_parse_back_to_the_same_bits() {
        for x in [
            0.0f64,
            0.15,
            std::f64::consts::FRAC_PI_2,
            -1e-300,
            std::f64::consts::TAU,
            0.03,
        ] {
            let lit = c_double(x);
            assert_eq!(lit.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{lit}");
        }
        for x in [0.12f32, 1.0, -3.5e-7, f32::MAX] {
            let lit = c_float(x);
            let back: f32 = lit.trim_end_matches('f').parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{lit}");
        }
    }
}
