#include <math.h>
#include <stddef.h>
#include <string.h>

#include "flow.h"
#include "homing.h"

#define HALF_TURN 3.14159265358979323846
#define RIGHT_ANGLE (0.5 * HALF_TURN)
#define DEG 0.017453292519943295
/* The flows' longest step: what a joint's path is sampled at, at the least, for the bounds. */
#define LONGEST_SAMPLE 0.5
#define SHORTEST_SAMPLE 0.02
/* How much room a route should leave before the search stops looking for a better one: a
 * sampled path can pass a bound between samples by a second-order amount. */
#define ENOUGH_MARGIN (1.0 * DEG)
/* A homing move is cut into this many pieces, their deltas' signs alternating where the choice
 * says so: the wheel then turns back and forth, and the later joints' drift largely cancels. */
#define HOMING_PARTS 4

typedef struct {
    double k, low, high, tolerance;
    double q[NH_STATES];
    double margin;     /* smallest distance to the bounds so far */
    double give_up;    /* a margin below this ends the walk (the try cannot win) */
    PureRoute *route;  /* motions are recorded here, or not at all (NULL) */
} Walker;

/* The choices a homing walk is made of. */
typedef struct {
    double delta[NH_JOINTS + 1]; /* for moving joint j (2..N): joint j-1's excursion from 90 deg */
    int parts;                   /* pieces a homing move is cut into */
    bool alternate;              /* pieces alternate their deltas' signs */
} Choice;

static bool walking(const Walker *w) { return w->margin >= w->give_up; }

static void observe(Walker *w) {
    for (int j = 1; j < NH_JOINTS; j++) {
        double room = fmin(w->q[j] - w->low, w->high - w->q[j]);
        if (!(room >= w->margin)) w->margin = isnan(room) ? -INFINITY : room;
    }
}

static void record(Walker *w, PureKind kind, double amount) {
    PureRoute *r = w->route;
    if (r == NULL) return;
    if (r->count >= NH_PURE_MAX_MOTIONS) {
        w->margin = -INFINITY;
        return;
    }
    r->kind[r->count] = (unsigned char)kind;
    r->amount[r->count] = amount;
    r->count++;
}

static void turn_joint1(Walker *w, double amount) {
    if (!walking(w)) return;
    record(w, PURE_JOINT1, amount);
    w->q[1] += amount;
    observe(w);
}

/* The wheel turns by `amount` with joint 1 held, sampled where the joints could first reach a
 * bound (none moves faster than k per radian of phi). */
static void turn_wheel(Walker *w, double amount) {
    if (!walking(w) || amount == 0.0) return;
    record(w, PURE_WHEEL, amount);
    double left = fabs(amount), direction = amount > 0.0 ? 1.0 : -1.0;
    while (left > 0.0 && walking(w)) {
        double room = fmax(w->margin, 0.0) - w->give_up;
        double h = fmin(left, fmin(LONGEST_SAMPLE, fmax(SHORTEST_SAMPLE, 0.5 * room / w->k)));
        if (nh_plant_flow(w->k, direction, 0.0, h, w->tolerance, h, 4, w->q) != 0) {
            w->margin = -INFINITY;
            return;
        }
        observe(w);
        left = h < left ? left - h : 0.0;
    }
}

static void replay_reversed(Walker *w, int first, int last) {
    for (int i = last - 1; i >= first && walking(w); i--) {
        if (w->route->kind[i] == PURE_JOINT1) turn_joint1(w, -w->route->amount[i]);
        else turn_wheel(w, -w->route->amount[i]);
    }
}

/* Joint j to `target`, joints 1..j-1 at 90 deg before (j >= 3) and after (j >= 2). */
static void move(Walker *w, const Choice *c, int j, double target, int parts) {
    if (j == 1) {
        turn_joint1(w, target - w->q[1]);
        return;
    }
    double from = w->q[j];
    for (int p = 0; p < parts && walking(w); p++) {
        double goal = from + (target - from) * (p + 1) / parts;
        double delta = (c->alternate && p % 2 == 1) ? -c->delta[j] : c->delta[j];
        int first = w->route->count;
        double before = w->q[j];
        move(w, c, j - 1, RIGHT_ANGLE + delta, 1);
        int last = w->route->count;
        double rate = w->k * cos(w->q[j - 1]);
        turn_wheel(w, (goal - before) / rate);
        replay_reversed(w, first, last);
    }
}

static void start_walk(Walker *w, double k, const double q[NH_STATES], double low, double tolerance,
                       double give_up, PureRoute *route) {
    w->k = k;
    w->low = low;
    w->high = HALF_TURN - low;
    w->tolerance = tolerance;
    memcpy(w->q, q, sizeof w->q);
    w->margin = INFINITY;
    w->give_up = give_up;
    w->route = route;
    route->count = 0;
    observe(w);
}

/* Level 2's delta is joint 1's own excursion, a pure motion that costs nothing: as far as the
 * bounds allow, for the shortest wheel motions and the least drift of the later joints. */
static void fill_choice(Choice *c, double low, double size, unsigned signs, bool alternate, int parts) {
    for (int j = 2; j <= NH_JOINTS; j++) {
        double magnitude = j == 2 ? RIGHT_ANGLE - low - 2.0 * DEG : size;
        c->delta[j] = ((signs >> (j - 2)) & 1u) ? magnitude : -magnitude;
    }
    c->alternate = alternate;
    c->parts = parts;
}

/* The deltas tried for levels 3..N (seven joints, 30 seeded pairs: 80% planned with these, 73%
 * with 45, 20 and 70 deg). */
static const double SIZES[] = {30.0 * DEG, 60.0 * DEG, 15.0 * DEG, 80.0 * DEG};
#define SIZE_COUNT (int)(sizeof SIZES / sizeof SIZES[0])

typedef enum { WALK_HOME, WALK_LAST } WalkKind;

/* One walk under choice c from q: home (joints 1..N-1 to 90 deg) or, from home, the last joint
 * to `last_target`. Writes into route; returns its margin. */
static double walk(double k, const double q[NH_STATES], double low, double tolerance, double give_up,
                   const Choice *c, WalkKind kind, double last_target, const PureRoute *prefix, PureRoute *route) {
    Walker w;
    start_walk(&w, k, q, low, tolerance, give_up, route);
    for (int i = 0; i < prefix->count && walking(&w); i++) {
        if (prefix->kind[i] == PURE_JOINT1) turn_joint1(&w, prefix->amount[i]);
        else turn_wheel(&w, prefix->amount[i]);
    }
    if (kind == WALK_HOME) {
        for (int j = 1; j < NH_JOINTS && walking(&w); j++) move(&w, c, j, RIGHT_ANGLE, c->parts);
    } else {
        move(&w, c, NH_JOINTS, last_target, 1);
    }
    return walking(&w) ? w.margin : -INFINITY;
}

/* First motions tried where no homing from the configuration itself keeps the bounds: joint 1
 * set to one of these, then the wheel turned by one of those. */
static const double FIRST_JOINT1[] = {2.5 * DEG, 177.5 * DEG, 90.0 * DEG, 45.0 * DEG, 135.0 * DEG};
static const double FIRST_WHEEL[] = {1.0, -1.0, 2.0, -2.0, 0.5, -0.5, 3.0, -3.0};
#define FIRST_JOINT1_COUNT (int)(sizeof FIRST_JOINT1 / sizeof FIRST_JOINT1[0])
#define FIRST_WHEEL_COUNT (int)(sizeof FIRST_WHEEL / sizeof FIRST_WHEEL[0])

static void copy_route(PureRoute *to, const PureRoute *from) {
    to->count = from->count;
    memcpy(to->kind, from->kind, (size_t)from->count * sizeof from->kind[0]);
    memcpy(to->amount, from->amount, (size_t)from->count * sizeof from->amount[0]);
}

/* The best walk over the choices into out (the first with ENOUGH_MARGIN ends the search); a walk
 * is abandoned where it falls below the best so far. Returns its margin, -INFINITY for none.
 * Homing walks start from the configuration itself, then after each first wheel motion. */
static double search(double k, const double q[NH_STATES], double low, double tolerance, WalkKind kind,
                     double last_target, PureRoute *out, PureRoute *scratch, PureRoute *prefix) {
    double best = -INFINITY;
    out->count = 0;
    unsigned sign_sets = 1u << (NH_JOINTS - 1);
    int first_moves = kind == WALK_HOME ? 1 + FIRST_JOINT1_COUNT * FIRST_WHEEL_COUNT : 1;
    for (int first = 0; first < first_moves; first++) {
        prefix->count = 0;
        if (first > 0) {
            prefix->count = 2;
            prefix->kind[0] = PURE_JOINT1;
            prefix->amount[0] = FIRST_JOINT1[(first - 1) % FIRST_JOINT1_COUNT] - q[1];
            prefix->kind[1] = PURE_WHEEL;
            prefix->amount[1] = FIRST_WHEEL[(first - 1) / FIRST_JOINT1_COUNT];
        }
        for (int size = 0; size < SIZE_COUNT; size++) {
            for (unsigned signs = 0; signs < sign_sets; signs++) {
                for (int alternate = 0; alternate < 2; alternate++) {
                    Choice c;
                    fill_choice(&c, low, SIZES[size], signs, alternate, kind == WALK_HOME ? HOMING_PARTS : 1);
                    double margin =
                        walk(k, q, low, tolerance, fmax(best, 0.0), &c, kind, last_target, prefix, scratch);
                    if (margin > best) {
                        best = margin;
                        copy_route(out, scratch);
                    }
                    if (best >= ENOUGH_MARGIN) return best;
                }
            }
        }
    }
    return best;
}

static double lower_bound(double min_sin) { return asin(fmin(fmax(min_sin, 0.0), 1.0)); }

double nh_homing_apply(double k, const PureRoute *route, int first, int last, double min_sin, double tolerance,
                       double q[NH_STATES]) {
    Walker w;
    PureRoute none = {.count = 0};
    start_walk(&w, k, q, lower_bound(min_sin), tolerance, -INFINITY, &none);
    w.route = NULL; /* replay only */
    for (int i = first; i < last; i++) {
        if (route->kind[i] == PURE_JOINT1) turn_joint1(&w, route->amount[i]);
        else turn_wheel(&w, route->amount[i]);
        if (w.margin == -INFINITY) break;
    }
    memcpy(q, w.q, sizeof w.q);
    return w.margin;
}

double nh_plan_homing(double k, const double q_start[NH_STATES], const double q_goal[NH_STATES], double min_sin,
                      double tolerance, HomingWork *work, PureRoute *route) {
    double low = lower_bound(min_sin);
    route->count = 0;
    PureRoute *scratch = &work->scratch, *prefix = &work->prefix;
    double margin = search(k, q_start, low, tolerance, WALK_HOME, 0.0, &work->start_home, scratch, prefix);
    if (margin < 0.0) return margin;
    margin = fmin(margin, search(k, q_goal, low, tolerance, WALK_HOME, 0.0, &work->goal_home, scratch, prefix));
    if (margin < 0.0) return margin;
    double home_start[NH_STATES], home_goal[NH_STATES];
    memcpy(home_start, q_start, sizeof home_start);
    memcpy(home_goal, q_goal, sizeof home_goal);
    nh_homing_apply(k, &work->start_home, 0, work->start_home.count, min_sin, tolerance, home_start);
    nh_homing_apply(k, &work->goal_home, 0, work->goal_home.count, min_sin, tolerance, home_goal);
    margin = fmin(margin,
                  search(k, home_start, low, tolerance, WALK_LAST, home_goal[NH_JOINTS], &work->last, scratch, prefix));
    if (margin < 0.0) return margin;
    const PureRoute *a = &work->start_home, *m = &work->last, *b = &work->goal_home;
    if (a->count + m->count + b->count > NH_PURE_MAX_MOTIONS) return -INFINITY;
    copy_route(route, a);
    for (int i = 0; i < m->count; i++) {
        route->kind[route->count] = m->kind[i];
        route->amount[route->count++] = m->amount[i];
    }
    for (int i = b->count - 1; i >= 0; i--) {
        route->kind[route->count] = b->kind[i];
        route->amount[route->count++] = -b->amount[i];
    }
    return margin;
}
