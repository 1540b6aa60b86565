//! The corridor robot's [`Executor`](super::Executor) and [`Feasibility`](super::Feasibility)
//! as C99 ([`TaskC`]): the median filter in `float`, odometry, headings and wheel speeds in
//! `double`, every expression in the Rust order, so the C gives the Rust command at every
//! frame. `<math.h>`: `sqrt` (the distance past an opening), `fmod` (Rust's `%` on `f64`) and
//! `round` (Rust's `f64::round`: half away from zero), all correctly rounded or exact.

use super::{Behavior, ExecutorConfig};
use crate::export_c::{c_double, c_float};
use crate::TaskC;

/// The C of the corridor controller reading the IR values at frame indices `channels`.
pub fn export(config: &ExecutorConfig, channels: [usize; 4]) -> TaskC {
    let c = config;
    let header = format!(
        "/* corridor robot: forward, turn-left, turn-right over four side IR sensors. */\n\
         #define ENGRAM_TASK_FILTER_FRAMES {filter}\n\
         #define ENGRAM_TASK_STALL_FRAMES {stall}u\n\
         #define ENGRAM_TASK_TURN_AGAIN_RESTARTS {restarts}\n\
         /* Frame indices of the left-front, left-rear, right-front, right-rear IR values. */\n\
         static const uint32_t engram_task_channels[4] = {{{ch0}, {ch1}, {ch2}, {ch3}}};\n",
        filter = c.filter_frames,
        stall = c.stall_frames,
        restarts = c.turn_again_restarts as u8,
        ch0 = channels[0],
        ch1 = channels[1],
        ch2 = channels[2],
        ch3 = channels[3],
    );
    let source = SOURCE
        .replace("@OPEN@", &c_float(c.open_threshold))
        .replace("@FORWARD_SPEED@", &c_double(c.forward_speed))
        .replace("@TURN_RATE@", &c_double(c.turn_rate))
        .replace("@CENTERING@", &c_double(c.centering_gain))
        .replace("@HEADING@", &c_double(c.heading_gain))
        .replace("@ADVANCE@", &c_double(c.junction_advance))
        .replace("@WHEEL_BASE@", &c_double(c.wheel_base))
        .replace("@PERIOD@", &c_double(c.frame_period))
        .replace("@FORWARD@", &Behavior::Forward.index().to_string())
        .replace("@LEFT@", &Behavior::TurnLeft.index().to_string())
        .replace("@RIGHT@", &Behavior::TurnRight.index().to_string())
        .replace("@PI@", &c_double(std::f64::consts::PI))
        .replace("@TAU@", &c_double(std::f64::consts::TAU))
        .replace("@HALF_PI@", &c_double(std::f64::consts::FRAC_PI_2));
    TaskC {
        header,
        source,
        libm: vec!["sqrt".into(), "fmod".into(), "round".into()],
        notes: Vec::new(),
    }
}

/// The controller; `@NAME@` are the config's values and the behaviors' indices.
const SOURCE: &str = r#"/* corridor robot: tasks/src/corridor/{feasibility,behavior}.rs, line for line. */
#define ENGRAM_TASK_FORWARD @FORWARD@u
#define ENGRAM_TASK_LEFT @LEFT@u
#define ENGRAM_TASK_RIGHT @RIGHT@u
#define ENGRAM_TASK_APPROACHING 0
#define ENGRAM_TASK_ROTATING 1
#define ENGRAM_TASK_DRIVING 2

/* Feasibility: the last ENGRAM_TASK_FILTER_FRAMES IR frames, oldest first, and their median. */
static float engram_task_history[ENGRAM_TASK_FILTER_FRAMES][4];
static uint32_t engram_task_history_len;
static float engram_task_filtered[4];

/* Executor. */
static double engram_task_theta, engram_task_px, engram_task_py;
static uint32_t engram_task_behavior;
static int engram_task_phase;
static double engram_task_heading, engram_task_target;
static float engram_task_values[3];
static int engram_task_left_open, engram_task_right_open;
static double engram_task_left_at[2], engram_task_right_at[2];
static uint32_t engram_task_stalled;

static int engram_task_finite(float x) {
    uint32_t bits;
    memcpy(&bits, &x, sizeof bits);
    return ((bits >> 23) & 0xFFu) != 0xFFu;
}

/* Rust's f32::total_cmp on finite values: -0 sorts before +0. */
static int engram_task_less(float a, float b) {
    uint32_t ba, bb;
    if (a < b) return 1;
    if (a > b) return 0;
    memcpy(&ba, &a, sizeof ba);
    memcpy(&bb, &b, sizeof bb);
    return (ba >> 31) > (bb >> 31);
}

static void engram_task_filter_reset(void) {
    int i;
    engram_task_history_len = 0;
    /* Neither side open until a frame says so: only forward is feasible. */
    for (i = 0; i < 4; i++) engram_task_filtered[i] = 0.5f;
}

static void engram_task_filter_observe(const float *frame) {
    float r[4], col[ENGRAM_TASK_FILTER_FRAMES], x;
    uint32_t i, j, k, n;
    for (i = 0; i < 4; i++) {
        /* A channel the frame does not have, or a non-finite value, reads as 0. */
        x = engram_task_channels[i] < ENGRAM_N_SENSORS ? frame[engram_task_channels[i]] : 0.0f;
        r[i] = engram_task_finite(x) ? x : 0.0f;
    }
    if (engram_task_history_len == ENGRAM_TASK_FILTER_FRAMES) {
        for (j = 1; j < ENGRAM_TASK_FILTER_FRAMES; j++)
            for (i = 0; i < 4; i++) engram_task_history[j - 1][i] = engram_task_history[j][i];
        engram_task_history_len--;
    }
    for (i = 0; i < 4; i++) engram_task_history[engram_task_history_len][i] = r[i];
    engram_task_history_len++;
    /* A median, not a mean: a single spike or dropout must not open or close a side. */
    n = engram_task_history_len;
    for (i = 0; i < 4; i++) {
        for (j = 0; j < n; j++) col[j] = engram_task_history[j][i];
        for (j = 1; j < n; j++) {
            x = col[j];
            for (k = j; k > 0 && engram_task_less(x, col[k - 1]); k--) col[k] = col[k - 1];
            col[k] = x;
        }
        engram_task_filtered[i] = col[n / 2];
    }
}

static int engram_task_left_open_now(void) {
    return engram_task_filtered[0] < @OPEN@ && engram_task_filtered[1] < @OPEN@;
}

static int engram_task_right_open_now(void) {
    return engram_task_filtered[2] < @OPEN@ && engram_task_filtered[3] < @OPEN@;
}

static uint32_t engram_task_feasible(void) {
    int lo = engram_task_left_open_now(), ro = engram_task_right_open_now();
    uint32_t mask = 0;
    /* At a junction (open on both sides) there is nothing to follow straight on. */
    if (!(lo && ro)) mask |= 1u << ENGRAM_TASK_FORWARD;
    if (lo) mask |= 1u << ENGRAM_TASK_LEFT;
    if (ro) mask |= 1u << ENGRAM_TASK_RIGHT;
    return mask;
}

static double engram_task_wrap(double a) {
    a = fmod(a, @TAU@);
    if (a > @PI@)
        a -= @TAU@;
    else if (a < -@PI@)
        a += @TAU@;
    return a;
}

static double engram_task_clamp(double x, double lo, double hi) {
    if (x < lo) x = lo;
    if (x > hi) x = hi;
    return x;
}

/* Executor::best_feasible over the first n <= 3 values: ties lowest index, a non-finite value
 * counts as -inf; 3 (no behavior) when nothing is feasible. */
#define ENGRAM_TASK_NONE 3u
static uint32_t engram_task_best(const float *values, uint32_t n, uint32_t mask) {
    uint32_t i, best = ENGRAM_TASK_NONE;
    float b = 0.0f, v;
    for (i = 0; i < n && i < 3; i++) {
        if ((mask & (1u << i)) == 0) continue;
        v = engram_task_finite(values[i]) ? values[i] : -(1.0f / 0.0f);
        if (best == ENGRAM_TASK_NONE || v > b) {
            best = i;
            b = v;
        }
    }
    return best;
}

static void engram_task_reset(void) {
    engram_task_filter_reset();
    engram_task_theta = 0.0;
    engram_task_px = 0.0;
    engram_task_py = 0.0;
    engram_task_behavior = ENGRAM_TASK_FORWARD;
    engram_task_phase = ENGRAM_TASK_DRIVING;
    engram_task_heading = 0.0;
    engram_task_target = 0.0;
    engram_task_values[0] = 1.0f;
    engram_task_values[1] = 0.0f;
    engram_task_values[2] = 0.0f;
    engram_task_left_open = 0;
    engram_task_right_open = 0;
    engram_task_stalled = 0;
}

static void engram_task_observe(const float *sensors, const engram_pose *pose) {
    int lo, ro;
    engram_task_filter_observe(sensors);
    engram_task_theta = pose->theta;
    engram_task_px = pose->x;
    engram_task_py = pose->y;
    lo = engram_task_left_open_now();
    ro = engram_task_right_open_now();
    if (lo && !engram_task_left_open) {
        engram_task_left_at[0] = engram_task_px;
        engram_task_left_at[1] = engram_task_py;
    }
    engram_task_left_open = lo;
    if (ro && !engram_task_right_open) {
        engram_task_right_at[0] = engram_task_px;
        engram_task_right_at[1] = engram_task_py;
    }
    engram_task_right_open = ro;
}

/* The robot has gone junction_advance past where the opening began. */
static int engram_task_advanced(const double *at) {
    double dx = engram_task_px - at[0], dy = engram_task_py - at[1];
    return sqrt(dx * dx + dy * dy) >= @ADVANCE@;
}

static double engram_task_snap(double theta) {
    return round(theta / @HALF_PI@) * @HALF_PI@;
}

static void engram_task_start(uint32_t b) {
    double base;
    /* A running behavior chosen again carries on, unless configured to restart turns. */
    if (b == engram_task_behavior &&
        (b == ENGRAM_TASK_FORWARD || !ENGRAM_TASK_TURN_AGAIN_RESTARTS))
        return;
    engram_task_behavior = b;
    base = engram_task_snap(engram_task_theta);
    engram_task_stalled = 0;
    if (b == ENGRAM_TASK_LEFT || b == ENGRAM_TASK_RIGHT) {
        engram_task_phase = ENGRAM_TASK_APPROACHING;
        engram_task_heading = base;
        engram_task_target = b == ENGRAM_TASK_LEFT ? base + @HALF_PI@ : base - @HALF_PI@;
    } else {
        engram_task_phase = ENGRAM_TASK_DRIVING;
        engram_task_heading = base;
    }
}

static uint32_t engram_task_decide(const float *values) {
    uint32_t i, chosen;
    for (i = 0; i < ENGRAM_N_ACTIONS && i < 3; i++) engram_task_values[i] = values[i];
    /* A turn, once begun, completes its 90 degrees. */
    if (engram_task_phase != ENGRAM_TASK_DRIVING) return engram_task_behavior;
    chosen = engram_task_best(values, ENGRAM_N_ACTIONS, engram_task_feasible());
    if (chosen == ENGRAM_TASK_NONE) return engram_task_behavior;
    engram_task_start(chosen);
    return chosen;
}

static double engram_task_hold(double heading) {
    return engram_task_clamp(@HEADING@ * engram_task_wrap(heading - engram_task_theta),
                             -@TURN_RATE@ / 2.0, @TURN_RATE@ / 2.0);
}

static void engram_task_drive(double heading, double *v, double *w) {
    int lo = engram_task_left_open_now(), ro = engram_task_right_open_now();
    double left, right;
    if (lo && ro) {
        /* A junction: stop and wait for the policy to choose a turn. */
        *v = 0.0;
        *w = 0.0;
        return;
    }
    *w = @HEADING@ * engram_task_wrap(heading - engram_task_theta);
    if (!lo && !ro) {
        left = (double)(engram_task_filtered[0] + engram_task_filtered[1]) / 2.0;
        right = (double)(engram_task_filtered[2] + engram_task_filtered[3]) / 2.0;
        *w -= @CENTERING@ * (left - right);
    }
    *v = @FORWARD_SPEED@;
    *w = engram_task_clamp(*w, -@TURN_RATE@ / 2.0, @TURN_RATE@ / 2.0);
}

static void engram_task_command(engram_policy_motor *out) {
    double v, w, err, half;
    uint32_t feasible, b;
    if (engram_task_phase == ENGRAM_TASK_APPROACHING) {
        int open = engram_task_target > engram_task_heading ? engram_task_left_open
                                                            : engram_task_right_open;
        const double *at = engram_task_target > engram_task_heading ? engram_task_left_at
                                                                    : engram_task_right_at;
        /* Rotate once in the opening's middle (at once where no opening is seen). */
        if (!open || engram_task_advanced(at)) engram_task_phase = ENGRAM_TASK_ROTATING;
    }
    if (engram_task_phase == ENGRAM_TASK_APPROACHING) {
        v = @FORWARD_SPEED@;
        w = engram_task_hold(engram_task_heading);
    } else if (engram_task_phase == ENGRAM_TASK_ROTATING) {
        err = engram_task_wrap(engram_task_target - engram_task_theta);
        if ((err < 0.0 ? -err : err) < 0.03) {
            engram_task_phase = ENGRAM_TASK_DRIVING;
            engram_task_heading = engram_task_target;
            engram_task_drive(engram_task_target, &v, &w);
        } else {
            /* Never more than ~60% of the remaining angle in one frame: no overshoot. */
            v = 0.0;
            w = engram_task_clamp(0.6 * err / @PERIOD@, -@TURN_RATE@, @TURN_RATE@);
        }
    } else {
        engram_task_drive(engram_task_heading, &v, &w);
    }
    feasible = engram_task_feasible();
    /* Blocked (forward at a junction) and no event came: after stall_frames the next-best
     * feasible behavior by the last values runs. */
    if (engram_task_behavior == ENGRAM_TASK_FORWARD && (feasible & 1u) == 0 && v == 0.0) {
        engram_task_stalled++;
        if (engram_task_stalled >= ENGRAM_TASK_STALL_FRAMES) {
            b = engram_task_best(engram_task_values, 3, feasible);
            if (b != ENGRAM_TASK_NONE) engram_task_start(b);
        }
    }
    half = w * @WHEEL_BASE@ / 2.0;
    out->left = (float)(v - half);
    out->right = (float)(v + half);
    out->behavior = engram_task_behavior;
    out->feasible = feasible;
}
"#;
