#include <math.h>
#include <string.h>

#include "tracking.h"

/* The progress rate is kept within this many times the plan's own pace: a motor that lags far
 * behind is not asked to race. */
#define RATE_MAX 3.0
/* A move has arrived when, after its time, the pull towards its end has fallen below this rate:
 * the motors then turn at a few per cent of the plan's speeds. */
#define ARRIVED_RATE 0.01
/* The reference is extrapolated at most this fraction of a segment beyond its ends (phi can
 * overshoot a segment's end while motor 1 reverses at a via configuration). */
#define EXTRAPOLATION 0.5
#define NH_TRACK_PI 3.14159265358979323846
/* The path loop's poles stay below this over the motors' lag (1/s times s): on 300 pairs 0.3
 * with gain 6 gave the smallest errors without a divergence (0.35 diverged once, 0.25 lost accuracy). */
#define LAG_GAIN 0.3
/* ... tuned for four joints, whose loop has four poles: with N of them the crossover grows with
 * N lambda, so the cap scales as 4 / N (at five joints the four-joint cap lost 7 of 20 tracked
 * pairs, 4 / 5 of it 1). */
#define LAG_GAIN_JOINTS 4.0
/* Tracking is lost past this path error (z2..z_{N+1}; the coordinates are at most k^(N-1)..k and pi in
 * size), or when a joint comes within half the clearance of a singular angle. */
#define LOST_ERROR 0.05
/* The schedule stops where motor 2's planned speed jumps by more than this, rad/s. */
#define JUMP_SPEED 1e-3
/* A segment whose b1 (phi's speed) is below this does not move phi: theta1 turns alone on it, or
 * nothing does (turn_theta1). */
#define MIN_WHEEL_SPEED 1e-12


static int stretches(const Route *move, double ends[NH_MAX_SEGMENTS]);

void nh_tracker_start(Tracker *tracker, const Route *route, const PlanRequest *request, double time) {
    memset(tracker, 0, sizeof *tracker);
    tracker->phase = route->count > 0 ? NH_TRACK_MOVING : NH_TRACK_IDLE;
    tracker->move = *route;
    tracker->request = *request;
    tracker->move_start = time;
    tracker->done_time = -1.0;
    tracker->last_time = NAN;
    tracker->stop_count = route->count > 0 ? stretches(route, tracker->stops) : 0;
}

void nh_tracker_start_pure(Tracker *tracker, const PurePlan *pure, const PlanRequest *request, double time) {
    memset(tracker, 0, sizeof *tracker);
    tracker->pure = true;
    tracker->phase = NH_TRACK_MOVING; /* an empty route (start = goal) is done at its first update */
    tracker->move.discs = request->discs;
    tracker->move.T = pure->timing.T;
    tracker->request = *request;
    tracker->move_start = time;
    tracker->done_time = -1.0;
    tracker->last_time = NAN;
    nh_sequence_start(&tracker->sequence, request->q_start, time);
}

bool nh_tracker_consistent(const Tracker *tracker) {
    const Route *move = &tracker->move;
    if (!nh_route_consistent(move)) return false;
    if (!nh_bool_bytes_valid(&tracker->pure)) return false;
    if (tracker->pure && (move->count != 0 || !nh_sequence_consistent(&tracker->sequence, NH_PURE_MAX_MOTIONS))) {
        return false;
    }
    if (tracker->phase < NH_TRACK_IDLE || tracker->phase > NH_TRACK_CORRECTING) return false;
    if (!nh_steering_consistent(&tracker->steering)) return false;
    if (!isfinite(tracker->correction_start)) return false;
    if (tracker->stop_count < 0 || tracker->stop_count > move->count) return false;
    for (int i = 0; i < tracker->stop_count; i++) {
        if (!isfinite(tracker->stops[i]) || (i > 0 && !(tracker->stops[i] >= tracker->stops[i - 1]))) return false;
    }
    if (tracker->phase == NH_TRACK_MOVING && tracker->stop_count < 1 && !tracker->pure) return false;
    if (tracker->phase != NH_TRACK_IDLE && move->count < 1 && !tracker->pure) return false;
    if (move->count > 0 && !(move->T > 0.0)) return false; /* the schedule's pace divides by it */
    /* The phases and the stopped flag agree: correcting only once stopped, moving only before. */
    if (!nh_bool_bytes_valid(&tracker->stopped)) return false;
    if (tracker->phase == NH_TRACK_CORRECTING && !tracker->stopped) return false;
    if (tracker->phase == NH_TRACK_MOVING && tracker->stopped) return false;
    if (tracker->segment < 0 || (move->count > 0 && tracker->segment >= move->count)) return false;
    for (int i = 0; i < move->count; i++) {
        if (!isfinite(move->segment[i].b[0]) || !isfinite(move->segment[i].T)) return false;
    }
    return tracker->corrections >= 0 && isfinite(tracker->move_start) && isfinite(move->T);
}

/* The largest joint error against the goal (phi is free). */
static double goal_error(const PlanRequest *request, const double q[NH_STATES]) {
    double worst = 0.0;
    for (int j = 1; j < NH_STATES; j++) worst = fmax(worst, fabs(q[j] - request->q_goal[j]));
    return worst;
}

/* A correction sequence's legs last at least this many motor lags (and the correction time), so
 * that the motors follow their profiles; each leg settles this many lags more before the next
 * (what is left of its tail overlaps the next leg), and the arm stops for STOP_LAGS after the
 * route before the first sequence is planned from where it is. */
#define LEG_LAGS 3.0
#define SETTLE_LAGS 2.0
#define STOP_LAGS 6.0
/* Without speed limits a sequence's profiles turn the motors at most this fast, rad/s; with
 * them, at this share of each limit. */
#define STEERING_SPEED 2.0
#define STEERING_SHARE 0.7

/* The path loop's gain: no faster than the motors' lag allows. */
static double loop_gain(const TrackingSettings *settings, double gain) {
    if (!(settings->lag > 0.0)) return gain;
    return fmin(gain, LAG_GAIN * fmin(1.0, LAG_GAIN_JOINTS / NH_JOINTS) / settings->lag);
}

/* Plan a correction sequence from q (where the arm is, or comes to rest) to the goal and start
 * it; false if none is usable. */
static bool start_sequence(Tracker *tracker, const TrackingSettings *settings, double time,
                           const double q[NH_STATES]) {
    SteeringRequest request = {.discs = tracker->request.discs, .min_sin = tracker->request.min_sin};
    for (int i = 0; i < 2; i++) {
        double limit = settings->u_limit[i];
        request.speed[i] = limit > 0.0 ? STEERING_SHARE * limit : STEERING_SPEED;
    }
    request.min_duration = fmax(settings->correction_time, fmax(LEG_LAGS * settings->lag, 2.0 * settings->hold));
    if (!nh_steering_plan(&request, q, tracker->request.q_goal, time, &tracker->steering)) return false;
    tracker->corrections++;
    return true;
}

/* The references of the correction sequence in force (zero once done); true when its last leg
 * has settled. */
static bool steer(Tracker *tracker, const TrackingSettings *settings, double time) {
    SteeringControl control = {
        .lag = settings->lag,
        .hold = settings->hold,
        .settle = SETTLE_LAGS * settings->lag + settings->hold,
    };
    return nh_steering_update(&tracker->steering, &control, time, tracker->reference);
}

/* How far each measured z_c, and the reference at the measured phi, can be off when the angles
 * come through encoders of this resolution (rounding: half a quantum each): the errors within
 * these bounds are noise, and feeding them back through gains of order 1 / b1^(N-1) would shake
 * the arm. To first order a joint's error moves z_c by |dz_c/dtheta_j| times it (central
 * differences of the chained form), and phi's moves the reference by its slope in phi:
 * dz_{c+1}/dphi = z_c, and w = dz2/dphi. Zero for exact angles. */
#define BOUND_STEP 1e-6
static void quantisation_bounds(const Discs *discs, const double q[NH_STATES], const double z[NH_CHAIN], double w,
                                double resolution, double bound[NH_CHAIN]) {
    double half = 0.5 * resolution;
    for (int c = 0; c < NH_CHAIN; c++) bound[c] = 0.0;
    if (!(half > 0.0)) return;
    double shifted[NH_STATES], up[NH_CHAIN], down[NH_CHAIN];
    memcpy(shifted, q, sizeof shifted);
    for (int j = 1; j <= NH_JOINTS; j++) {
        shifted[j] = q[j] + BOUND_STEP;
        nh_to_chained(discs, shifted, up);
        shifted[j] = q[j] - BOUND_STEP;
        nh_to_chained(discs, shifted, down);
        shifted[j] = q[j];
        for (int c = 1; c < NH_CHAIN; c++) bound[c] += half * fabs(up[c] - down[c]) / (2.0 * BOUND_STEP);
    }
    bound[1] += half * fabs(w);
    for (int c = 2; c < NH_CHAIN; c++) bound[c] += half * fabs(z[c - 1]);
}

/* Motor 2's speed per unit rate where segment i starts (at_end false) or ends. */
static double joint_speed(const Route *move, int i, bool at_end) {
    const Plan *segment = &move->segment[i];
    double z[NH_CHAIN], v1, v2, u1, u2;
    nh_plan_evaluate(segment, at_end ? segment->T : 0.0, z, &v1, &v2);
    nh_chained_motor_inputs(&move->discs, z, v1, v2, &u1, &u2);
    return u2;
}

/* Whether the motors' speeds jump where segment i + 1 begins: phi reverses (a via configuration,
 * the turn of an out-and-back route) or motor 2's speed changes there by more than JUMP_SPEED
 * (a via configuration that phi passes through: a lagging motor cannot jump). */
static bool jumps(const Route *move, int i) {
    if (move->segment[i + 1].b[0] * move->segment[i].b[0] <= 0.0) return true;
    return fabs(joint_speed(move, i + 1, false) - joint_speed(move, i, true)) > JUMP_SPEED;
}

/* The stretches between stops (the move's end, and where the motors' speeds jump), as path
 * times; returns their count. Once at the start of tracking (the joints' speeds take some work). */
static int stretches(const Route *move, double ends[NH_MAX_SEGMENTS]) {
    int count = 0;
    for (int i = 0; i < move->count; i++) {
        bool stop = i + 1 == move->count || jumps(move, i);
        if (stop) ends[count++] = i + 1 == move->count ? move->T : move->offset[i + 1];
    }
    return count;
}

/* Where the schedule puts the path time after `elapsed` seconds of the move, and its rate. The
 * arm starts and stops smoothly: at the move's start and end, and where phi reverses (a via
 * configuration, the turn of an out-and-back correction), the rate ramps between 0 and 1 along
 * half a cosine, so that lagging motors are never asked for a jump in speed. The ramps share
 * `ramp` seconds among the stretches between stops (each at most half its stretch), so a move
 * takes its planned time plus `ramp` whatever its stops (a via route with a full ramp at both
 * stops took twice that; on 300 pairs sharing cost 72.0 -> 68.7% within 1e-2 deg). */
static void schedule(const Tracker *tracker, double ramp, double elapsed, double *path_time, double *rate) {
    const double *ends = tracker->stops;
    double start = 0.0, clock = 0.0;
    int count = tracker->stop_count;
    *path_time = 0.0;
    *rate = 0.0;
    if (elapsed <= 0.0) return;
    for (int i = 0; i < count; i++) {
        double length = ends[i] - start, r = fmin(ramp / count, 0.5 * length);
        double u = elapsed - clock;
        if (u < length + r) {
            if (r <= 0.0) {
                *path_time = start + u, *rate = 1.0;
            } else if (u < r) {
                *path_time = start + 0.5 * u - r / (2.0 * NH_TRACK_PI) * sin(NH_TRACK_PI * u / r);
                *rate = 0.5 * (1.0 - cos(NH_TRACK_PI * u / r));
            } else if (u < length) {
                *path_time = start + u - 0.5 * r, *rate = 1.0;
            } else {
                double w = u - length;
                *path_time = start + length - 0.5 * r + 0.5 * w + r / (2.0 * NH_TRACK_PI) * sin(NH_TRACK_PI * w / r);
                *rate = 0.5 * (1.0 + cos(NH_TRACK_PI * w / r));
            }
            return;
        }
        clock += length + r;
        start = ends[i];
    }
    *path_time = tracker->move.T;
}

/* The schedule's whole duration: the route's horizon plus a ramp per stretch. */
static double scheduled_duration(const Tracker *tracker, double ramp) {
    const double *ends = tracker->stops;
    double start = 0.0, total = 0.0;
    int count = tracker->stop_count;
    for (int i = 0; i < count; i++) {
        total += (ends[i] - start) + fmin(ramp / count, 0.5 * (ends[i] - start));
        start = ends[i];
    }
    return total;
}

/* The schedule at `time` and `lag` ahead of it (the motors lag their references by about that),
 * its rates per second of time: with its ramps it runs in the route's own time T, its middle a
 * little faster. */
typedef struct {
    double path_time, rate;             /* at `time` */
    double path_time_ahead, rate_ahead; /* at time + lag */
} Scheduled;

static Scheduled scheduled_at(const Tracker *tracker, const TrackingSettings *settings, double time) {
    double pace = scheduled_duration(tracker, settings->ramp_time) / tracker->move.T;
    double elapsed = pace * (time - tracker->move_start);
    Scheduled clock;
    schedule(tracker, settings->ramp_time, elapsed, &clock.path_time, &clock.rate);
    schedule(tracker, settings->ramp_time, elapsed + pace * settings->lag, &clock.path_time_ahead, &clock.rate_ahead);
    clock.rate *= pace;
    clock.rate_ahead *= pace;
    return clock;
}

/* A segment that does not move phi turns theta1 alone, or nothing (start = goal). The family
 * plans one for a goal that differs from the start in theta1 only, and from five joints on it
 * can be the only plan there is. The measured phi cannot say how far along such a segment the arm
 * is, so its path time is the schedule's. Motor 2 follows the segment's theta1 as planned (led by
 * the lag, like follow's feedforward) with a proportional pull on theta1's error, at the same
 * bounded gain as the path loop; motor 1 holds. Its rate is the schedule's plus theta1's share
 * of the segment's travel still to go, so a lagging or clipped motor 2 is awaited; then the route
 * ends as any other: stopped, then corrected from rest. Only a route's last segment may be of
 * this kind (the segment in force follows the measured phi: robust makes no other). */
static void turn_theta1(Tracker *tracker, const TrackingSettings *settings, double time, const double q[NH_STATES],
                        const Plan *segment) {
    const Route *move = &tracker->move;
    Scheduled clock = scheduled_at(tracker, settings, time);
    double start = move->offset[tracker->segment];
    double tau = fmax(0.0, fmin(segment->T, clock.path_time - start));
    double tau_ahead = fmax(0.0, fmin(segment->T, clock.path_time_ahead - start));
    double z[NH_CHAIN], z_ahead[NH_CHAIN], measured[NH_CHAIN], planned[NH_STATES], v1, v2, u1, u2_ahead;
    nh_plan_evaluate(segment, tau, z, &v1, &v2);
    nh_from_chained(&move->discs, z, planned);
    nh_plan_evaluate(segment, tau_ahead, z_ahead, &v1, &v2);
    nh_chained_motor_inputs(&move->discs, z_ahead, 0.0, v2, &u1, &u2_ahead); /* per unit rate */
    nh_to_chained(&move->discs, q, measured);
    tracker->chained_error = 0.0;
    for (int c = 1; c < NH_CHAIN; c++) tracker->chained_error = fmax(tracker->chained_error, fabs(measured[c] - z[c]));
    double ends[2][NH_STATES];
    for (int i = 0; i < 2; i++) {
        double z_end[NH_CHAIN];
        nh_plan_evaluate(segment, i * segment->T, z_end, &v1, &v2);
        nh_from_chained(&move->discs, z_end, ends[i]);
    }
    double travel = fabs(ends[1][1] - ends[0][1]);
    tracker->path_time = start + tau;
    tracker->rate = clock.rate + (travel > 0.0 ? fabs(ends[1][1] - q[1]) / travel : 0.0);
    tracker->reference[0] = 0.0;
    double u2 = clock.rate_ahead * u2_ahead + loop_gain(settings, settings->gain) * (planned[1] - q[1]);
    double limit = settings->u_limit[1]; /* the schedule runs in time: at the limit, theta1 lags */
    tracker->reference[1] = limit > 0.0 ? fmax(-limit, fmin(limit, u2)) : u2;
}

/* References for the move in force; fills everything but the phase. */
static void follow(Tracker *tracker, const TrackingSettings *settings, double time, const double q[NH_STATES]) {
    const Route *move = &tracker->move;
    const Plan *segment;
    double tau;
    for (;;) { /* the segment in force: the measured phi says how far along it the arm is */
        segment = &move->segment[tracker->segment];
        tau = (q[0] - segment->poly[0][0]) / segment->b[0];
        if (tracker->segment + 1 < move->count && tau >= segment->T) {
            tracker->segment++;
        } else {
            break;
        }
    }
    double b1 = segment->b[0];
    const Discs *discs = &move->discs;
    if (!(fabs(b1) > MIN_WHEEL_SPEED)) {
        turn_theta1(tracker, settings, time, q, segment);
        return;
    }
    tracker->path_time = move->offset[tracker->segment] + tau;
    /* The motors lag their references by about settings->lag: the scheduled rate is taken that
     * much ahead, and so is the feedforward below (a lead that makes up for the lag). */
    Scheduled clock = scheduled_at(tracker, settings, time);
    double scheduled = clock.path_time, nominal_ahead = clock.rate_ahead;
    /* The pull on the progress is a loop through motor 1 as well: the same bound on its gain. */
    double pull = loop_gain(settings, settings->progress_gain);
    double rate = nominal_ahead + pull * (scheduled - tracker->path_time);
    rate = fmax(-RATE_MAX, fmin(RATE_MAX, rate));
    /* Moving backwards along the path (after an overshoot) runs the error dynamics in reverse:
     * the gains of odd order change sign so that the error still decays in time. */
    double sigma = rate >= 0.0 ? 1.0 : -1.0;
    double reach = EXTRAPOLATION * segment->T;
    double at = fmax(-reach, fmin(segment->T + reach, tau));
    double z[NH_CHAIN], error[NH_CHAIN], a_measured, e_measured;
    nh_to_chained_transform(discs, q, z, &a_measured, &e_measured);
    int length = NH_POLY_LEN;
    tracker->chained_error = 0.0;
    double deadband[NH_CHAIN], z_at[NH_CHAIN], slope_at = nh_poly_slope(segment->poly[1], length, at);
    for (int c = 0; c < NH_CHAIN; c++) z_at[c] = nh_poly_value(segment->poly[c], length, at);
    quantisation_bounds(discs, q, z, slope_at / b1, settings->resolution, deadband);
    for (int c = 1; c < NH_CHAIN; c++) {
        error[c] = z[c] - z_at[c];
        tracker->chained_error = fmax(tracker->chained_error, fabs(error[c]));
        error[c] = copysign(fmax(0.0, fabs(error[c]) - deadband[c]), error[c]);
    }
    /* The motors answer a reference about `lag` later: a path loop much faster than that would
     * fight them (at 5 rad/s loops the default gain diverged). */
    double lambda = loop_gain(settings, settings->gain);
    /* All N poles at -lambda: the error e_c of z_{c+1} is fed back with binomial(N, c)
     * (sigma lambda)^c / b1^(c-1) (for four joints 4, 6, 4, 1). */
    double feedback = 0.0, gain = 1.0, binomial = 1.0;
    for (int c = 1; c < NH_CHAIN; c++) {
        binomial = binomial * (NH_JOINTS - c + 1) / c;
        gain *= sigma * lambda / (c > 1 ? b1 : 1.0);
        feedback += binomial * gain * error[c];
    }
    double w = slope_at - feedback;
    /* The reference is held over the next communication step (taken as long as the last one):
     * its feedforward part is the plan's mean speed over that stretch of path (Simpson's rule),
     * not its value at the step's start, which would leave an error of the order of the step.
     * The motors lag like a first-order loop of time constant `lag`, whose exact inverse is
     * u + lag du/dt: over the step that adds lag times the change of u across it, divided by
     * the step. (Per unit rate; the rate's own ramps are led by taking the schedule `lag` ahead.) */
    double hold_shift = 0.0;
    if (settings->hold > 0.0) {
        double ahead = rate * settings->hold, z_ref[NH_CHAIN], u_ff[3], u1_ff;
        nh_chained_motor_inputs(discs, z_at, b1, slope_at, &u1_ff, &u_ff[0]); /* the stretch starts at `at` */
        for (int i = 1; i < 3; i++) {
            double t_ref = fmax(-reach, fmin(segment->T + reach, at + 0.5 * i * ahead));
            for (int c = 0; c < NH_CHAIN; c++) z_ref[c] = nh_poly_value(segment->poly[c], length, t_ref);
            nh_chained_motor_inputs(discs, z_ref, b1, nh_poly_slope(segment->poly[1], length, t_ref), &u1_ff, &u_ff[i]);
        }
        hold_shift = (u_ff[0] + 4.0 * u_ff[1] + u_ff[2]) / 6.0 - u_ff[0] +
                     settings->lag * (u_ff[2] - u_ff[0]) / settings->hold;
    }
    /* Both speeds are proportional to the rate: per unit of it, u1 = b1 and u2 = (a b1 - w) / d.
     * A limit scales the rate, so the arm slows on the path instead of leaving it. */
    /* The transform at the measured configuration, per unit rate: u2 = (w - a b1) / e, where the
     * joints are on the chained form's branch (off it joints_clear loses the track). It comes
     * with z from the same sines and cosines; no inverse from z is needed. */
    bool inside = true;
    for (int j = 1; j < NH_JOINTS; j++) inside = inside && q[j] > 0.0 && q[j] < NH_TRACK_PI;
    double u2_measured = inside ? (w - a_measured * b1) / e_measured : 0.0;
    double per_rate[2] = {b1, inside ? u2_measured + hold_shift : 0.0};
    for (int i = 0; i < 2; i++) {
        double limit = settings->u_limit[i];
        if (limit > 0.0 && fabs(rate * per_rate[i]) > limit) rate = copysign(limit / fabs(per_rate[i]), rate);
    }
    tracker->rate = rate;
    tracker->reference[0] = rate * per_rate[0];
    tracker->reference[1] = rate * per_rate[1];
}

/* The progress rate measured since the last update, less the one encoder count a still arm may
 * still show (resolution: the angle quantum of the measurement, 0 if exact). */
static double measured_rate(Tracker *tracker, double time, const double q[NH_STATES], double resolution) {
    double rate = INFINITY;
    double b1 = tracker->move.segment[tracker->segment].b[0];
    if (!(fabs(b1) > MIN_WHEEL_SPEED)) {
        rate = 0.0; /* phi stands still: turn_theta1's rate says how far theta1 has to go */
    } else if (isfinite(tracker->last_time) && time > tracker->last_time) {
        double moved = fmax(0.0, fabs(q[0] - tracker->last_phi) - resolution);
        rate = moved / fabs(b1) / (time - tracker->last_time);
    }
    tracker->last_time = time;
    tracker->last_phi = q[0];
    return rate;
}

/* Whether the measured joints 1..N-1 stay clear of the singular angles (half the clearance; the
 * last joint drives nothing). */
static bool joints_clear(const Tracker *tracker, const double q[NH_STATES]) {
    for (int j = 1; j < NH_JOINTS; j++) {
        if (!(q[j] > 0.0 && q[j] < NH_TRACK_PI && sin(q[j]) >= 0.5 * tracker->request.min_sin)) return false;
    }
    return true;
}

static void lose(Tracker *tracker, double time) {
    tracker->phase = NH_TRACK_LOST;
    tracker->reference[0] = tracker->reference[1] = 0.0;
    if (tracker->done_time < 0.0) tracker->done_time = time;
}

static void finish(Tracker *tracker, double time) {
    tracker->phase = NH_TRACK_DONE;
    tracker->done_time = time;
}

/* An encoder cannot tell the goal closer than its count. */
static double tolerance(const TrackingSettings *settings) {
    return fmax(settings->goal_tolerance, settings->resolution);
}

/* The route has ended: the arm stops, and then it is done within the tolerance or corrected
 * (judged at rest: a lagging arm still creeps when the route's pull has died away). */
static void route_ended(Tracker *tracker, const TrackingSettings *settings, double time) {
    if (settings->max_corrections < 1) {
        finish(tracker, time);
        return;
    }
    tracker->phase = NH_TRACK_CORRECTING;
    tracker->stopped = true;
    tracker->path_time = tracker->move.T; /* the route is done: the sequences leave it */
    memset(&tracker->steering, 0, sizeof tracker->steering);
    tracker->correction_start = time + STOP_LAGS * settings->lag + settings->hold;
    tracker->reference[0] = tracker->reference[1] = 0.0;
}

/* Correcting: the stop before the first sequence, the sequences, and what decides the next one. */
static void correct(Tracker *tracker, const TrackingSettings *settings, double time, const double q[NH_STATES]) {
    if (tracker->steering.count == 0) { /* stopping: the route's last motion dies away */
        tracker->reference[0] = tracker->reference[1] = 0.0;
        if (time < tracker->correction_start) return;
        if (tracker->goal_error > tolerance(settings) && start_sequence(tracker, settings, time, q)) {
            steer(tracker, settings, time);
        } else {
            finish(tracker, time);
        }
        return;
    }
    if (!steer(tracker, settings, time)) return;
    /* The sequence is over: the next one starts from where the arm comes to rest, while the
     * loops still settle (their remaining travel is known: each one's last target). */
    double rest[NH_STATES];
    if (!nh_steering_rest(&tracker->steering, &tracker->request.discs, q, rest)) {
        finish(tracker, time);
    } else if (goal_error(&tracker->request, rest) <= tolerance(settings) ||
               tracker->corrections >= settings->max_corrections) {
        finish(tracker, time);
    } else if (start_sequence(tracker, settings, time, rest)) {
        steer(tracker, settings, time);
    } else {
        finish(tracker, time);
    }
}

/* A homing route's next motion waits until both motor angles are this close to the route's
 * (rad; an encoder's count where coarser), but at most this many lags past its settling. */
#define MOTION_TOLERANCE 2e-6
#define MOTION_PATIENCE_LAGS 20.0

/* The pull on a motor angle is one loop around its speed loop, not the path loop's chain of N
 * poles: its gain is bounded by the lag alone. */
static double position_gain(const TrackingSettings *settings) {
    if (!(settings->lag > 0.0)) return settings->gain;
    return fmin(settings->gain, LAG_GAIN / settings->lag);
}

/* A homing route's motions, one after the other (sequence.h), then the correction sequences. */
static SequenceControl sequence_control(const TrackingSettings *settings) {
    return (SequenceControl){
        .lag = settings->lag,
        .hold = settings->hold,
        .settle = SETTLE_LAGS * settings->lag + settings->hold,
        .gain = position_gain(settings),
        .u_limit = {settings->u_limit[0], settings->u_limit[1]},
        .share = STEERING_SHARE,
        .min_duration = fmax(LEG_LAGS * settings->lag, 2.0 * settings->hold),
        .tolerance = fmax(MOTION_TOLERANCE, settings->resolution),
        .patience = MOTION_PATIENCE_LAGS * settings->lag + settings->hold,
    };
}

double nh_tracker_time_bound(const Tracker *tracker, const TrackingSettings *settings, const PurePlan *pure,
                             double hold) {
    if (tracker->pure) {
        if (!pure) return tracker->move.T;
        TrackingSettings held = *settings;
        held.hold = hold;
        SequenceControl control = sequence_control(&held);
        return nh_sequence_time_bound(pure, &control, hold);
    }
    if (tracker->move.count < 1 || !(tracker->move.T > 0.0)) return tracker->move.T;
    return scheduled_duration(tracker, settings->ramp_time);
}

static void run_motions(Tracker *tracker, const TrackingSettings *settings, double time, const double q[NH_STATES],
                        const PurePlan *pure) {
    SequenceControl control = sequence_control(settings);
    bool done = nh_sequence_update(&tracker->sequence, pure, &control, time, q, tracker->reference,
                                   &tracker->chained_error, &tracker->path_time);
    bool clear = isfinite(tracker->reference[0]) && isfinite(tracker->reference[1]) && joints_clear(tracker, q);
    if (!clear) {
        lose(tracker, time);
    } else if (done && tracker->phase == NH_TRACK_MOVING) {
        route_ended(tracker, settings, time);
    }
}

void nh_tracker_update(Tracker *tracker, const TrackingSettings *settings, double time,
                       const double q[NH_STATES], const PurePlan *pure) {
    tracker->goal_error = goal_error(&tracker->request, q);
    bool runs = tracker->pure ? pure != NULL && tracker->sequence.motion <= pure->route.count : tracker->move.count > 0;
    if (tracker->phase == NH_TRACK_IDLE || tracker->phase == NH_TRACK_LOST || !runs) {
        tracker->reference[0] = tracker->reference[1] = 0.0;
        return;
    }
    if (tracker->stopped) { /* the route has ended: correcting, or done and still */
        if (!joints_clear(tracker, q)) {
            lose(tracker, time);
        } else if (tracker->phase == NH_TRACK_CORRECTING) {
            correct(tracker, settings, time, q);
            if (!(isfinite(tracker->reference[0]) && isfinite(tracker->reference[1]))) lose(tracker, time);
        } else {
            tracker->reference[0] = tracker->reference[1] = 0.0;
        }
        return;
    }
    if (tracker->pure) {
        run_motions(tracker, settings, time, q, pure);
        return;
    }
    follow(tracker, settings, time, q);
    bool clear = isfinite(tracker->reference[0]) && isfinite(tracker->reference[1]) && joints_clear(tracker, q);
    if (!clear || !(tracker->chained_error <= LOST_ERROR)) {
        lose(tracker, time);
        return;
    }
    tracker->measured_rate = measured_rate(tracker, time, q, settings->resolution);
    if (tracker->phase != NH_TRACK_MOVING) return; /* done: hold the path's end */
    bool over = time - tracker->move_start >= tracker->move.T;
    /* Arrived: the controller asks for almost no motion and the arm has almost stopped (a
     * lagging motor still turns after its reference has fallen). */
    bool arrived = over && tracker->segment == tracker->move.count - 1 && fabs(tracker->rate) < ARRIVED_RATE &&
                   tracker->measured_rate < ARRIVED_RATE;
    if (arrived) route_ended(tracker, settings, time);
}
