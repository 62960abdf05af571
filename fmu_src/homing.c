#include <math.h>
#include <stddef.h>
#include <string.h>

#include "flow.h"
#include "homing.h"

#define HALF_TURN 3.14159265358979323846
#define RIGHT_ANGLE (0.5 * HALF_TURN)
#define DEG 0.017453292519943295
/* A wheel motion's path is sampled for the bounds every LONGEST_SAMPLE rad of phi at the
 * least, and more closely near a bound: where a joint can first reach it (none moves faster
 * than k per radian, the largest disc ratio), but never closer than SHORTEST_SAMPLE / k, between
 * whose samples a joint can pass a bound by at most k^2 h^2 / 8 = 5e-5 rad (|theta''| <= k^2
 * per rad^2).
 * ACCEPTED_ROOM covers that: a route with less is not taken. */
#define LONGEST_SAMPLE 0.5
#define SHORTEST_SAMPLE 0.02
#define ACCEPTED_ROOM 1e-4
/* How much room a route should leave before the search stops looking for a better one: a
 * sampled path can pass a bound between samples by a second-order amount. */
#define ENOUGH_MARGIN (1.0 * DEG)
/* Joint 1's own swing (level 2's delta) stops this far inside the clearance: a joint-1 motion
 * costs nothing, and the largest swing makes the wheel motions shortest and the drift least. */
#define JOINT1_ROOM (2.0 * DEG)
/* Flow steps one homing search may take: about a second at most. Three and ten times as much
 * planned the same 20 of 40 eight-joint pairs. */
#define SEARCH_BUDGET 1000000L
/* The search walks its candidates at this accuracy where the caller's is finer: it judges room
 * (1e-4 rad and more) and computes amounts, and the route it picks is replayed at the caller's
 * tolerance and must end on the goal. On 300 seeded six-joint pairs this cut the flows' series
 * work by 22% and planned the same 281; the replays missed by at most 6e-12 rad (eight joints,
 * 40 pairs, the same 18 planned). At 1e-10 one of those 18 was lost. */
#define SEARCH_TOLERANCE 1e-11

/* The pieces a homing move is cut into, fewest first (the fewest motions), their deltas' signs
 * alternating where the choice says so: the wheel then turns back and forth, and the later
 * joints' drift largely cancels. Four pieces alone gave 2.7 times the motions (233 against 86
 * for five joints) and fewer seven-joint routes. Eight to 32 come last: eight and sixteen alone
 * homed 10 more of 2,000 seeded six-joint configurations (34 failed instead of 44), and with the
 * split swings below 25 more; 32 (with swings in 8) 11 more of 2,000 seven-joint ones (25
 * failed instead of 36, at the same median time) and 3 more of 100 eight-joint ones. */
static const struct {
    int pieces;
    bool alternate;
} PIECES[] = {{1, false}, {2, false}, {2, true},  {4, false},  {4, true},  {8, false},
              {8, true},  {16, false}, {16, true}, {32, false}, {32, true}};
/* The finest cuts (moves in 32 pieces, swings in 8) for up to seven joints: bench_planners
 * planned 98.05% of 2,000 seven-joint pairs with them, 95.85% without, but 73.5% of 200
 * eight-joint pairs against 81.5%: there a tangled search spends its budget on them before the
 * coarser cuts after another first motion find a route. */
#define FINEST_CUTS (NH_JOINTS <= 7)
#define PIECE_COUNT ((int)(sizeof PIECES / sizeof PIECES[0]) - (FINEST_CUTS ? 0 : 2))
/* The pieces each swing of joint j-1 is cut into, alternating in sign, for levels j >= 3 (tried
 * after the whole swings). What fails to home is a tangle further up: a joint near 0 or 180 deg
 * drives the next one, near its bound too, at up to k per radian of the wheel, and a whole
 * swing turns the wheel a radian or more one way. Split swings turn it back and forth: of 2,000
 * seeded six-joint configurations 1 failed instead of 44 (34 with 8 and 16 pieces alone), of
 * 200 seven-joint ones 6 instead of 25, at the same median time (at 4,096 motions; eight joints
 * gained nothing there, 11 of 60 failed); splitting the swings within the swings too homed 1
 * more seven-joint configuration and no eight-joint one. What fails now is the same tangle
 * higher up, or a route beyond NH_PURE_MAX_MOTIONS. */
static const int SWING_PIECES[] = {1, 2, 4, 8};
#define SWING_PIECE_COUNT ((int)(sizeof SWING_PIECES / sizeof SWING_PIECES[0]) - (FINEST_CUTS ? 0 : 1))
/* The sizes of the deltas for levels 3..N. Seven sizes from 15 to 80 deg planned no more pairs
 * than these three, only slower. */
static const double SIZES[] = {45.0 * DEG, 20.0 * DEG, 70.0 * DEG};
#define SIZE_COUNT (int)(sizeof SIZES / sizeof SIZES[0])
/* First motions tried where no homing from the configuration itself keeps the bounds: joint 1
 * set to 90 deg plus one of these times its largest swing, then the wheel turned by one of
 * those (rad); where none of those 50 serves, two of them in turn, of the first 8 wheel amounts
 * (1,600 more). The failing searches had spent under a fifth of their budget: on 300 seeded
 * six-joint pairs the second motion planned 288 instead of 281, on 200 seven-joint ones 165
 * instead of 161, and a third one none more. The quarter radian homed 2, 2 and 0 more of three
 * sets of 300 six-joint pairs, and in the pairs 1 more at three times the failures' cost. */
static const double FIRST_JOINT1[] = {-1.0, 1.0, 0.0, -0.5, 0.5};
static const double FIRST_WHEEL[] = {1.0, -1.0, 2.0, -2.0, 0.5, -0.5, 3.0, -3.0, 0.25, -0.25};
#define FIRST_JOINT1_COUNT (int)(sizeof FIRST_JOINT1 / sizeof FIRST_JOINT1[0])
#define FIRST_WHEEL_COUNT (int)(sizeof FIRST_WHEEL / sizeof FIRST_WHEEL[0])
#define FIRST_CHOICES (FIRST_JOINT1_COUNT * FIRST_WHEEL_COUNT)
#define PAIR_CHOICES (FIRST_JOINT1_COUNT * 8) /* the first 8 wheel amounts */

typedef struct {
    Discs discs;
    double fastest; /* the largest disc ratio: no joint moves faster per radian of phi */
    double low, high, tolerance;
    double q[NH_STATES];
    double margin;    /* smallest distance to the bounds so far */
    double give_up;   /* a margin below this ends the walk (the try cannot win) */
    PureRoute *route; /* motions are recorded here, or not at all (NULL) */
    long *budget;     /* flow steps the search may still take (NULL: no bound) */
} Walker;

/* The choices a walk is made of, by level j = 2..N (the level that moves joint j). */
typedef struct {
    double delta[NH_JOINTS + 1];   /* joint j-1's excursion from 90 deg, signed */
    bool alternate[NH_JOINTS + 1]; /* moving joint j in pieces: they alternate their deltas' signs */
    int swing_pieces[NH_JOINTS + 1]; /* each swing of joint j-1 in this many pieces of alternating sign */
} Choice;

static bool walking(const Walker *w) { return w->margin >= w->give_up && (!w->budget || *w->budget > 0); }

/* Updates the margin; returns the current room of joints 2..N-1, the ones a wheel motion moves
 * (joint 1's own room, often the margin, does not change while the wheel turns). */
static double observe(Walker *w) {
    double moving = INFINITY;
    for (int j = 1; j < NH_JOINTS; j++) {
        double room = fmin(w->q[j] - w->low, w->high - w->q[j]);
        if (!(room >= w->margin)) w->margin = isnan(room) ? -INFINITY : room;
        if (j > 1) moving = fmin(moving, room);
    }
    return moving;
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
    if (!isfinite(amount)) {
        w->margin = -INFINITY;
        return;
    }
    record(w, PURE_JOINT1, amount);
    w->q[1] += amount;
    observe(w);
}

/* The wheel turns by `amount` with joint 1 held, sampled where the moving joints could first
 * reach a bound (none moves faster than the largest ratio per radian of phi). */
static void turn_wheel(Walker *w, double amount) {
    if (!walking(w) || amount == 0.0) return;
    if (!(fabs(amount) <= NH_HOMING_LONGEST_WHEEL)) { /* NaN too */
        w->margin = -INFINITY;
        return;
    }
    record(w, PURE_WHEEL, amount);
    double left = fabs(amount), direction = amount > 0.0 ? 1.0 : -1.0;
    double moving = observe(w);
    while (left > 0.0 && walking(w)) {
        double room = fmax(moving, 0.0) - fmax(w->give_up, 0.0);
        double h = fmin(left, fmin(LONGEST_SAMPLE, fmax(SHORTEST_SAMPLE, 0.5 * room) / w->fastest));
        if (w->budget) --*w->budget;
        if (nh_plant_flow(&w->discs, direction, 0.0, h, w->tolerance, h, 4, w->q) != 0) {
            w->margin = -INFINITY;
            return;
        }
        moving = observe(w);
        left = h < left ? left - h : 0.0;
    }
}

static void turn(Walker *w, unsigned char kind, double amount) {
    if (kind == PURE_JOINT1) turn_joint1(w, amount);
    else turn_wheel(w, amount);
}

static void replay_reversed(Walker *w, int first, int last) {
    for (int i = last - 1; i >= first && walking(w); i--) turn(w, w->route->kind[i], -w->route->amount[i]);
}

static void move_pieces(Walker *w, const Choice *c, int j, double target, int parts, bool alternate);

/* Joint j to `target` in `parts` pieces, joints 1..j-1 at 90 deg before (j >= 3) and after
 * (j >= 2). Each piece: joint j-1 out to 90 + delta (its own move, in the choice's swing
 * pieces), the wheel, and that swing reversed. */
static void move(Walker *w, const Choice *c, int j, double target, int parts) {
    move_pieces(w, c, j, target, parts, c->alternate[j]);
}

static void move_pieces(Walker *w, const Choice *c, int j, double target, int parts, bool alternate) {
    if (j == 1) {
        turn_joint1(w, target - w->q[1]);
        return;
    }
    double from = w->q[j];
    for (int p = 0; p < parts && walking(w); p++) {
        double goal = from + (target - from) * (p + 1) / parts;
        double delta = (alternate && p % 2 == 1) ? -c->delta[j] : c->delta[j];
        int first = w->route->count;
        double before = w->q[j];
        if (NH_JOINTS >= 3 && j >= 3 && c->swing_pieces[j] > 1) { /* joint j-1 swings back and forth */
            move_pieces(w, c, j - 1, RIGHT_ANGLE + delta, c->swing_pieces[j], true);
        } else {
            move(w, c, j - 1, RIGHT_ANGLE + delta, 1);
        }
        int last = w->route->count;
        double rate = w->discs.k[j - 2] * cos(w->q[j - 1]); /* disc j-1 turns joint j */
        turn_wheel(w, (goal - before) / rate);
        replay_reversed(w, first, last);
    }
}

static void start_walk(Walker *w, const Discs *discs, const double q[NH_STATES], double low, double tolerance,
                       PureRoute *route) {
    w->discs = *discs;
    w->fastest = nh_discs_largest(discs);
    w->low = low;
    w->high = HALF_TURN - low;
    w->tolerance = tolerance;
    memcpy(w->q, q, sizeof w->q);
    w->margin = INFINITY;
    w->give_up = -INFINITY;
    w->route = route;
    w->budget = NULL;
    if (route) route->count = 0;
    observe(w);
}

static void copy_route(PureRoute *to, const PureRoute *from) {
    to->count = from->count;
    memcpy(to->kind, from->kind, (size_t)from->count * sizeof from->kind[0]);
    memcpy(to->amount, from->amount, (size_t)from->count * sizeof from->amount[0]);
}

static double joint1_swing(double low) { return RIGHT_ANGLE - low - JOINT1_ROOM; }

/* The size of level j's delta: joint 1's largest swing for level 2, else SIZES[size] within it. */
static double swing_size(int j, int size, double low) {
    return j == 2 ? joint1_swing(low) : fmin(SIZES[size], joint1_swing(low));
}

/* ---- homing: a depth-first search over the levels --------------------------------------------
 * Joint j is homed under each option of its own level (its driver's delta: size and sign; the
 * pieces; the pieces of the driver's swings), the earlier levels' choices kept, since joint j's moves reuse them in their inner
 * swings. A branch ends where its margin falls below the best route's (or 0); the first route
 * with ENOUGH_MARGIN ends the search, and so does the budget. Searching level by level rather
 * than over whole choices (one size for all levels) planned 96.3% of 300 six-joint pairs instead
 * of 93.7%, and 77.5% of 40 seven-joint ones instead of 72.5% at a median 22 ms instead of 463. */

typedef struct {
    double best;
    long budget; /* flow steps left */
    PureRoute *out;
    double home[NH_STATES]; /* where the best route ends */
} Descent;

typedef struct {
    double q[NH_STATES];
    double margin;
    int count;
} Mark;

static Mark mark(const Walker *w) {
    Mark m = {.margin = w->margin, .count = w->route->count};
    memcpy(m.q, w->q, sizeof m.q);
    return m;
}

static void back_to(Walker *w, const Mark *m) {
    memcpy(w->q, m->q, sizeof w->q);
    w->margin = m->margin;
    w->route->count = m->count;
}

static void descend(Descent *d, Walker *w, Choice *c, int j) {
    if (j == NH_JOINTS) { /* joints 1..N-1 at home */
        if (w->margin > d->best && w->margin >= ACCEPTED_ROOM) {
            d->best = w->margin;
            copy_route(d->out, w->route);
            memcpy(d->home, w->q, sizeof d->home);
        }
        return;
    }
    Mark before = mark(w);
    int sizes = j == 2 ? 1 : SIZE_COUNT;
    for (int swing = 0; swing < (j >= 3 ? SWING_PIECE_COUNT : 1); swing++) {
        for (int piece = 0; piece < PIECE_COUNT; piece++) {
            for (int size = 0; size < sizes; size++) {
                for (int sign = 0; sign < 2; sign++) {
                    if (d->budget <= 0 || d->best >= ENOUGH_MARGIN) return;
                    /* The finer cuts look for a route where the coarse ones found none, not for
                     * more room: a search for room went on through three times the options (the
                     * p99 plan time of five joints rose from 12 to 354 ms). */
                    if ((swing > 0 || PIECES[piece].pieces > 4) && d->best >= ACCEPTED_ROOM) return;
                    double magnitude = swing_size(j, size, w->low);
                    c->delta[j] = sign ? -magnitude : magnitude;
                    c->alternate[j] = PIECES[piece].alternate;
                    c->swing_pieces[j] = SWING_PIECES[swing];
                    w->give_up = fmax(d->best, 0.0);
                    move(w, c, j, RIGHT_ANGLE, PIECES[piece].pieces);
                    if (walking(w)) descend(d, w, c, j + 1);
                    back_to(w, &before);
                }
            }
        }
    }
}

/* First motion `choice` (0 .. FIRST_CHOICES - 1): joint 1 to its angle, then the wheel turned. */
static void first_motion(Walker *w, int choice) {
    double joint1 = RIGHT_ANGLE + FIRST_JOINT1[choice % FIRST_JOINT1_COUNT] * joint1_swing(w->low);
    turn_joint1(w, joint1 - w->q[1]);
    turn_wheel(w, FIRST_WHEEL[choice / FIRST_JOINT1_COUNT]);
}

/* Whether the pair of first motions a, b repeats a try: with joint 1 at the same angle both times
 * it is one wheel motion of the summed amount, a try of its own only if that sum is not 0 and
 * not a single first motion's. */
static bool repeats_a_try(int a, int b) {
    if (a % FIRST_JOINT1_COUNT != b % FIRST_JOINT1_COUNT) return false;
    double sum = FIRST_WHEEL[a / FIRST_JOINT1_COUNT] + FIRST_WHEEL[b / FIRST_JOINT1_COUNT];
    if (sum == 0.0) return true;
    for (int i = 0; i < FIRST_WHEEL_COUNT; i++) {
        if (FIRST_WHEEL[i] == sum) return true;
    }
    return false;
}

/* The best homing of q into out, and where it ends into home: from q itself, then after each
 * first motion, then after each pair of them (but not a pair whose first motion alone broke the
 * bounds, nor one that repeats a try: 1,440 of the 1,600 pairs are walked; on 150 six-joint
 * configurations that took 1.87 s to 1.6 s with the same routes). */
static double search_home(const Discs *discs, const double q[NH_STATES], double low, double tolerance, PureRoute *out,
                          PureRoute *scratch, double home[NH_STATES]) {
    Descent d = {.best = -INFINITY, .budget = SEARCH_BUDGET, .out = out, .home = {0.0}};
    bool kept[FIRST_CHOICES] = {false}; /* first motion i alone stayed within the bounds */
    out->count = 0;
    for (int first = 0; first < 1 + FIRST_CHOICES + PAIR_CHOICES * PAIR_CHOICES && d.budget > 0; first++) {
        int a = (first - 1 - FIRST_CHOICES) % PAIR_CHOICES, b = (first - 1 - FIRST_CHOICES) / PAIR_CHOICES;
        if (first > FIRST_CHOICES && (!kept[a] || repeats_a_try(a, b))) continue;
        Walker w;
        start_walk(&w, discs, q, low, tolerance, scratch);
        w.give_up = 0.0;
        w.budget = &d.budget;
        if (first > FIRST_CHOICES) { /* a pair: the lower digit first */
            first_motion(&w, a);
            first_motion(&w, b);
        } else if (first > 0) {
            first_motion(&w, first - 1);
            kept[first - 1] = walking(&w);
        }
        turn_joint1(&w, RIGHT_ANGLE - w.q[1]); /* joint 1 home: level 1 */
        if (!walking(&w)) continue;
        Choice c = {{0.0}, {false}, {0}};
        descend(&d, &w, &c, 2);
        if (d.budget <= 0 || d.best >= ENOUGH_MARGIN) break;
    }
    memcpy(home, d.home, sizeof d.home);
    return d.best;
}

/* From home, the last joint to `target`: one move, over one delta size for all levels and a
 * sign for each (2^(N-1) sign sets; a walk is abandoned below the best so far). */
static double search_last(const Discs *discs, const double q[NH_STATES], double low, double tolerance, double target,
                          PureRoute *out, PureRoute *scratch) {
    double best = -INFINITY;
    out->count = 0;
    for (int size = 0; size < SIZE_COUNT; size++) {
        for (unsigned signs = 0; signs < (1u << (NH_JOINTS - 1)); signs++) {
            Choice c = {{0.0}, {false}, {0}};
            for (int j = 2; j <= NH_JOINTS; j++) {
                double magnitude = swing_size(j, size, low);
                c.delta[j] = ((signs >> (j - 2)) & 1u) ? -magnitude : magnitude;
            }
            Walker w;
            start_walk(&w, discs, q, low, tolerance, scratch);
            w.give_up = fmax(best, 0.0);
            move(&w, &c, NH_JOINTS, target, 1);
            if (walking(&w) && w.margin > best && w.margin >= ACCEPTED_ROOM) {
                best = w.margin;
                copy_route(out, scratch);
            }
            if (best >= ENOUGH_MARGIN) return best;
        }
    }
    return best;
}

static double lower_bound(double min_sin) { return asin(fmin(fmax(min_sin, 0.0), 1.0)); }

double nh_homing_apply(const Discs *discs, const PureRoute *route, int first, int last, double min_sin, double tolerance,
                       double q[NH_STATES]) {
    Walker w;
    start_walk(&w, discs, q, lower_bound(min_sin), tolerance, NULL); /* replays, records nothing */
    first = first < 0 ? 0 : first;
    last = last > route->count ? route->count : last;
    for (int i = first; i < last && w.margin != -INFINITY; i++) turn(&w, route->kind[i], route->amount[i]);
    memcpy(q, w.q, sizeof w.q);
    return w.margin;
}

double nh_homing_wheel_travel(const PureRoute *route) {
    double travel = 0.0;
    for (int i = 0; i < route->count; i++) travel += route->kind[i] == PURE_WHEEL ? fabs(route->amount[i]) : 0.0;
    return travel;
}

static bool plannable(const Discs *discs, const double q_start[NH_STATES], const double q_goal[NH_STATES], double min_sin,
                      double tolerance) {
    for (int i = 0; i + 1 < NH_JOINTS; i++) {
        if (!(isfinite(discs->k[i]) && discs->k[i] >= NH_HOMING_MIN_K)) return false;
    }
    if (!(tolerance > 0.0 && tolerance <= 1e-6)) return false;
    if (!(min_sin >= 0.0 && min_sin < 1.0)) return false;
    for (int i = 0; i < NH_STATES; i++) {
        if (!isfinite(q_start[i]) || !isfinite(q_goal[i])) return false;
    }
    return true;
}

/* Adjacent joint-1 motions as one (the searches leave them where a swing's reversal meets the
 * next swing: about one motion in nine for five joints). */
static void merge_joint1_motions(PureRoute *route) {
    int kept = 0;
    for (int i = 0; i < route->count; i++) {
        if (route->amount[i] == 0.0) continue; /* nothing to turn (a joint already at 90 deg) */
        bool joins = kept > 0 && route->kind[i] == PURE_JOINT1 && route->kind[kept - 1] == PURE_JOINT1;
        if (joins) {
            route->amount[kept - 1] += route->amount[i];
        } else {
            route->kind[kept] = route->kind[i];
            route->amount[kept++] = route->amount[i];
        }
    }
    route->count = kept;
}

static bool joint1_only(const double q_start[NH_STATES], const double q_goal[NH_STATES]) {
    for (int j = 2; j <= NH_JOINTS; j++) {
        if (q_start[j] != q_goal[j]) return false;
    }
    return true;
}

/* A goal that differs from the start in joint 1 alone is one joint-1 motion (none for the start
 * itself): nothing else moves, and joint 1 stays between its two ends. */
static double turn_joint1_only(const double q_start[NH_STATES], const double q_goal[NH_STATES], double low,
                               HomingWork *work, PureRoute *route) {
    double room = INFINITY;
    for (int j = 1; j < NH_JOINTS; j++) {
        room = fmin(room, fmin(fmin(q_start[j], q_goal[j]) - low, HALF_TURN - low - fmax(q_start[j], q_goal[j])));
    }
    if (!(room >= ACCEPTED_ROOM)) return -INFINITY;
    double amount = q_goal[1] - q_start[1];
    if (amount != 0.0) {
        route->kind[0] = PURE_JOINT1;
        route->amount[0] = amount;
        route->count = 1;
    }
    work->end_miss = 0.0;
    return room;
}

double nh_plan_homing(const Discs *discs, const double q_start[NH_STATES], const double q_goal[NH_STATES], double min_sin,
                      double tolerance, HomingWork *work, PureRoute *route) {
    route->count = 0;
    work->end_miss = INFINITY;
    if (!plannable(discs, q_start, q_goal, min_sin, tolerance)) return -INFINITY;
    double low = lower_bound(min_sin);
    if (joint1_only(q_start, q_goal)) return turn_joint1_only(q_start, q_goal, low, work, route);
    /* Nothing depends on the last joint's own angle: plan its travel from 0. */
    double start[NH_STATES], goal[NH_STATES];
    memcpy(start, q_start, sizeof start);
    memcpy(goal, q_goal, sizeof goal);
    start[NH_JOINTS] = 0.0;
    goal[NH_JOINTS] = q_goal[NH_JOINTS] - q_start[NH_JOINTS];
    PureRoute *scratch = &work->scratch;
    double home_start[NH_STATES], home_goal[NH_STATES], walk = fmax(tolerance, SEARCH_TOLERANCE);
    double margin = search_home(discs, start, low, walk, &work->start_home, scratch, home_start);
    if (margin < 0.0) return -INFINITY;
    margin = fmin(margin, search_home(discs, goal, low, walk, &work->goal_home, scratch, home_goal));
    if (margin < 0.0) return -INFINITY;
    double last = home_goal[NH_JOINTS];
    margin = fmin(margin, search_last(discs, home_start, low, walk, last, &work->last, scratch));
    if (margin < 0.0) return -INFINITY;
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
    merge_joint1_motions(route);
    if (!(nh_homing_wheel_travel(route) <= NH_HOMING_LONGEST_TRAVEL)) {
        route->count = 0;
        return -INFINITY;
    }
    /* The pieces meet at home only to the flows' accuracy, and a long last move amplifies what
     * is left: the whole route, replayed, must end on the goal. */
    double end[NH_STATES];
    memcpy(end, start, sizeof end);
    double replayed = nh_homing_apply(discs, route, 0, route->count, min_sin, tolerance, end);
    double miss = 0.0;
    for (int j = 1; j <= NH_JOINTS; j++) miss = fmax(miss, fabs(end[j] - goal[j]));
    work->end_miss = miss;
    if (!(miss <= NH_HOMING_END_ERROR) || !(replayed >= ACCEPTED_ROOM)) {
        route->count = 0;
        return -INFINITY;
    }
    return fmin(margin, replayed);
}
