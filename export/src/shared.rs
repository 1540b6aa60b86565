//! [`SharedPolicy`]: an exported policy built as a shared library
//! (`cc -std=c99 -O2 -shared -fPIC engram_policy.c -lm -o libengram_policy.so`), loaded to run
//! on the emulated robot's side ([`engram_serial::emulator::run_onboard`]): the same C a
//! microcontroller runs, called the way its firmware would.

use std::path::{Path, PathBuf};

use engram_serial::emulator::{OnboardPolicy, OnboardStep};
use engram_serial::protocol::SensorFrame;

use crate::ExportError;

type ResetFn = unsafe extern "C" fn();
type PoseFn = unsafe extern "C" fn(f64, f64, f64);
type StepFn = unsafe extern "C" fn(*const f32, *mut u8);

/// Bytes kept for one `engram_policy_motor` (its size grows with the action count).
const MOTOR_BYTES: usize = 1024;

/// An exported policy in a shared library.
pub struct SharedPolicy {
    path: PathBuf,
    reset: ResetFn,
    pose: PoseFn,
    step: StepFn,
    n_sensors: usize,
    motor: Box<[u64; MOTOR_BYTES / 8]>,
}

impl std::fmt::Debug for SharedPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedPolicy")
            .field("path", &self.path)
            .field("n_sensors", &self.n_sensors)
            .finish_non_exhaustive()
    }
}

impl SharedPolicy {
    /// Loads the library at `path` (never unloaded) and checks its symbols and sizes.
    ///
    /// # Safety
    /// `path` is a library built from `engram export --c` output: loading runs its
    /// initialisers, and its functions are called with the exported signatures. Its state is
    /// static: one `SharedPolicy` per library file in a process.
    pub unsafe fn load(path: &Path) -> Result<Self, ExportError> {
        let bad = |reason: String| ExportError::Library {
            path: path.to_path_buf(),
            reason,
        };
        // SAFETY: the caller vouches for the library.
        let lib = unsafe { libloading::Library::new(path) }.map_err(|e| bad(e.to_string()))?;
        let lib: &'static libloading::Library = Box::leak(Box::new(lib));
        macro_rules! symbol {
            ($name:literal, $ty:ty) => {
                // SAFETY: the exported policy defines it with this type.
                *unsafe { lib.get::<$ty>($name.as_bytes()) }
                    .map_err(|e| bad(format!("no symbol {}: {e}", $name)))?
            };
        }
        let reset = symbol!("engram_policy_reset", ResetFn);
        let pose = symbol!("engram_policy_pose", PoseFn);
        let step = symbol!("engram_policy_step", StepFn);
        let n_sensors: *const u32 = symbol!("engram_policy_n_sensors", *const u32);
        let motor_size: *const u32 = symbol!("engram_policy_motor_size", *const u32);
        // SAFETY: `const uint32_t` data symbols of the library, which stays loaded.
        let (n_sensors, motor_size) = unsafe { (*n_sensors as usize, *motor_size as usize) };
        if motor_size > MOTOR_BYTES {
            return Err(bad(format!(
                "engram_policy_motor is {motor_size} bytes, at most {MOTOR_BYTES} are kept"
            )));
        }
        Ok(Self {
            path: path.to_path_buf(),
            reset,
            pose,
            step,
            n_sensors,
            motor: Box::new([0; MOTOR_BYTES / 8]),
        })
    }

    /// `ENGRAM_N_SENSORS` of the export.
    pub fn n_sensors(&self) -> usize {
        self.n_sensors
    }
}

impl OnboardPolicy for SharedPolicy {
    fn reset(&mut self) {
        // SAFETY: the exported function, no arguments.
        unsafe { (self.reset)() }
    }

    fn step(&mut self, frame: &SensorFrame) -> OnboardStep {
        let mut values = vec![f32::NAN; self.n_sensors];
        // A frame of another length: its values where they fit, the rest NaN (the sensor rule
        // holds them).
        for (v, x) in values.iter_mut().zip(&frame.values) {
            *v = *x;
        }
        let o = &frame.odometry;
        let out = self.motor.as_mut_ptr().cast::<u8>();
        // SAFETY: `values` holds ENGRAM_N_SENSORS floats; `out` has room for the motor struct
        // (checked at load) and is 8-aligned.
        unsafe {
            (self.pose)(o.x as f64, o.y as f64, o.theta as f64);
            (self.step)(values.as_ptr(), out);
        }
        // SAFETY: left, right, behavior, feasible and decision are the struct's first five
        // fields (two floats, three uint32_t) in every export.
        unsafe {
            let f = out.cast::<f32>();
            let u = out.cast::<u32>();
            OnboardStep {
                left: *f,
                right: *f.add(1),
                behavior: *u.add(2),
                feasible: *u.add(3),
                decision: *u.add(4) != 0,
            }
        }
    }
}
