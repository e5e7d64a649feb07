/* The plant on the wall clock, in C on rcl: vdp_plant's plant node (plant_node.py with
 * plant_clocks.py's WallClock and timing.py) for the ideal loop, with its topics, QoS,
 * handshake, parameters, timing record, run info, status, stats and exit codes, so that
 * the recorder and the analysis read its bags as the Python plant's.  What it does not do
 * (lockstep, perturbations, controller switches, dopri5) it refuses by name (exit 2).
 *
 * After the handshake it integrates step k at tick k+1, loop start + (k+1) dt / real time
 * factor on the steady clock, holding the newest command that has arrived; a tick that
 * falls behind runs at once.  Each state is integrated by the same RK4, in the same order
 * of operations as dynamics.py (-ffp-contract=off), so that the direct loop fed the
 * commands its bag says each step held gives the same states bit for bit. */
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <rcl_yaml_param_parser/parser.h>
#include <rcutils/logging_macros.h>
#include <rosidl_runtime_c/primitives_sequence_functions.h>
#include <rosidl_runtime_c/string_functions.h>
#include <geometry_msgs/msg/wrench_stamped.h>
#include <rosgraph_msgs/msg/clock.h>
#include <sensor_msgs/msg/joint_state.h>
#include <std_msgs/msg/string.h>
#include <trajectory_msgs/msg/joint_trajectory.h>

#include "rcl_node.h"

const char * program_name = "native_plant";

#define NODE "plant"
#define NS_PER_S 1000000000LL
static const double MAX_T_END_S = 2147483647.0;  /* a stamp's seconds are an int32 */
static const double PROGRESS_PERIOD_S = 0.25;  /* of the recorder's heartbeat */
static const double ACK_TIMEOUT_S = 5.0, FAILED_ACK_TIMEOUT_S = 0.5, STATS_ACK_S = 2.0;
/* timing.TIMING_FIELDS: what /vdp/timing holds of a step, in `position` */
static const char * TIMING_FIELDS[] = {"age_steps", "latency_s", "late", "tick_lag_s"};

static volatile sig_atomic_t interrupted = 0;
static void on_signal(int signum) { (void)signum; interrupted = 1; }

/* ---- parameters ---------------------------------------------------------------------- */

typedef enum { DOUBLE, BOOLEAN, TEXT } Kind;
typedef struct {
  const char * name;
  Kind kind;
  double number;
  bool flag;
  const char * text;
} Parameter;

/* The Python plant's parameters but its perturbations' settings, with its defaults but the
 * clock's, in name order (the run info lists them so).  tests/ros/test_native_plant.py holds
 * the run info of the two plants the same. */
#define D(name, value) {name, DOUBLE, value, false, NULL}
#define B(name, value) {name, BOOLEAN, 0.0, value, NULL}
#define S(name, value) {name, TEXT, 0.0, false, value}
static Parameter PARAMETERS[] = {
  S("active_controller", ""), D("atol", 1e-10), S("clock", "wall"), D("dt", 0.01),
  S("integrator", "rk4"), D("mu", 1.0), D("real_time_factor", 1.0),
  D("recorder_timeout", 1.5), D("resend_period", 0.05), D("rtol", 1e-6), S("standby", ""),
  D("startup_timeout", 30.0), D("state_bound", 1e6), D("step_timeout", 5.0),
  S("switch_at", ""), D("t_end", 50.0), D("v0", 0.0), B("wait_for_recorder", true),
  D("x0", 1.0),
};
#define N_PARAMETERS (sizeof PARAMETERS / sizeof PARAMETERS[0])
/* Where a node's overrides are: its own section of a parameter file, or every node's. */
static const char * SECTIONS[] = {"/" NODE, NODE, "/**", "**", "/*"};
#define N_SECTIONS (sizeof SECTIONS / sizeof SECTIONS[0])

/* The one-line refusal of a bad parameter, before anything starts: exit 2. */
static void refuse(const char * format, ...) __attribute__((format(printf, 1, 2), noreturn));
static void refuse(const char * format, ...)
{
  va_list args;
  va_start(args, format);
  fputs("error: ", stderr);
  vfprintf(stderr, format, args);
  fputc('\n', stderr);
  va_end(args);
  fflush(stderr);
  _exit(2);  /* no atexit handlers: rcl's and Fast DDS's are not for a half-started node */
}

static Parameter * declared(const char * name)
{
  for (size_t i = 0; i < N_PARAMETERS; i++) {
    if (strcmp(PARAMETERS[i].name, name) == 0) {
      return &PARAMETERS[i];
    }
  }
  return NULL;
}

static void take_override(Parameter * p, const rcl_variant_t * value)
{
  if (p->kind == DOUBLE && value->double_value) {
    p->number = *value->double_value;
  } else if (p->kind == BOOLEAN && value->bool_value) {
    p->flag = *value->bool_value;
  } else if (p->kind == TEXT && value->string_value) {
    p->text = value->string_value;
  } else {
    refuse("%s: must be a %s", p->name,
           p->kind == DOUBLE ? "double (1.0, not 1)" : p->kind == BOOLEAN ? "bool" : "string");
  }
}

/* Every override given (-p, parameter files) into PARAMETERS; a name the plant does not
 * have is refused, as the Python plant refuses it.  `params` stays owned: texts point in. */
static void read_overrides(const rcl_params_t * params)
{
  for (size_t s = N_SECTIONS; s-- > 0;) {  /* the node's own section last: it wins */
    for (size_t n = 0; params && n < params->num_nodes; n++) {
      if (strcmp(params->node_names[n], SECTIONS[s]) != 0) {
        continue;
      }
      const rcl_node_params_t * section = &params->params[n];
      for (size_t i = 0; i < section->num_params; i++) {
        const char * name = section->parameter_names[i];
        Parameter * p = declared(name);
        if (p) {
          take_override(p, &section->parameter_values[i]);
        } else if (strcmp(name, "use_sim_time") && strcmp(name, "start_type_description_service")) {
          Text known = {0};
          for (size_t k = 0; k < N_PARAMETERS; k++) {
            text_append(&known, "%s%s", k ? ", " : "", PARAMETERS[k].name);
          }
          refuse("%s: not a parameter of the native plant (the ideal loop on the wall clock; "
                 "perturbations need vdp_plant's plant); it has %s", name, known.data);
        }
      }
    }
  }
}

static double number(const char * name) { return declared(name)->number; }
static const char * text(const char * name) { return declared(name)->text; }

static const char * repr(double value)
{
  static char out[4][32];
  static int next = 0;
  next = (next + 1) % 4;
  return float_repr(out[next], sizeof out[next], value);
}

/* validation.finite_number's checks, with its messages. */
static double finite_number(const char * name, bool positive, bool nonnegative)
{
  double value = number(name);
  if (!isfinite(value)) {
    refuse("%s: must be a finite number, got %s", name, repr(value));
  }
  if (positive && value <= 0.0) {
    refuse("%s: must be > 0, got %s", name, repr(value));
  }
  if (nonnegative && value < 0.0) {
    refuse("%s: must be >= 0, got %s", name, repr(value));
  }
  return value;
}

/* A text parameter that must be `only`: what the native plant does not do is refused. */
static void only(const char * name, const char * value, const char * why)
{
  if (strcmp(text(name), value) != 0) {
    refuse("%s: %s, got '%s'", name, why, text(name));
  }
}

/* ---- the plant ----------------------------------------------------------------------- */

typedef struct {
  rcl_context_t context;
  rcl_node_t node;
  rcl_publisher_t clock_pub, state_pub, timing_pub, status_pub, info_pub, stats_pub;
  rcl_subscription_t command_sub, info_sub, desired_sub, progress_sub;
  rcl_wait_set_t wait_set;
  rosgraph_msgs__msg__Clock clock_msg;
  sensor_msgs__msg__JointState state_msg, timing_msg;
  /* the model, the grid, the clock */
  double mu, x, v, state_bound, tick_s;
  int64_t dt_ns, n_steps, k;
  double step_timeout, startup_timeout, resend_period, recorder_timeout;
  bool wait_for_recorder;
  /* the handshake */
  bool handshake_done, controller_announced, desired_at_0, recorder_ready, has_pending;
  double pending_force, held_force, started, loop_started, loop_s, last_progress, recorder_seen;
  const char * status;
  Text reason;
  /* timing.WallClockTiming: by state index j, when state j went out (NaN: not waiting for
   * its command), its command's latency (NaN: not yet), and by step k what its tick held */
  int64_t held, ticked, reported;  /* the newest command held; the steps ticked, reported */
  double * sent_at, * latency, * tick_lag;
  int64_t * age;
  bool * late;
} Plant;

static double t_of(const Plant * p, int64_t k) { return (double)(k * p->dt_ns) / 1e9; }

static void stamp(builtin_interfaces__msg__Time * out, int64_t ns)
{
  out->sec = (int32_t)(ns / NS_PER_S);
  out->nanosec = (uint32_t)(ns % NS_PER_S);
}

/* dynamics.vdp_acceleration and rk4_step, operation for operation. */
static double acceleration(double x, double v, double force, double mu)
{
  return force + mu * (1.0 - x * x) * v - x;
}

static void rk4_step(double * x_io, double * v_io, double force, double mu, double dt)
{
  double x = *x_io, v = *v_io;
  double k1x = v, k1v = acceleration(x, v, force, mu);
  double h = 0.5 * dt;
  double k2x = v + h * k1v;
  double k2v = acceleration(x + h * k1x, k2x, force, mu);
  double k3x = v + h * k2v;
  double k3v = acceleration(x + h * k2x, k3x, force, mu);
  double k4x = v + dt * k3v;
  double k4v = acceleration(x + dt * k3x, k4x, force, mu);
  *x_io = x + dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
  *v_io = v + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
}

/* timebase.time_grid's checks and arithmetic, with its messages. */
static void time_grid(Plant * p)
{
  double dt = finite_number("dt", true, false), t_end = finite_number("t_end", true, false);
  if (t_end > MAX_T_END_S) {
    refuse("t_end: must be at most 2147483647 s (a stamp's seconds are an int32), got %s",
           repr(t_end));
  }
  if (dt > t_end) {
    refuse("dt: must divide t_end into a whole number of steps, got dt=%s, t_end=%s",
           repr(dt), repr(t_end));
  }
  double dt_ns = nearbyint(dt * 1e9);  /* Python's round(): half to even */
  if (dt_ns < 1 || fabs(dt_ns - dt * 1e9) > 1e-6 * dt * 1e9) {
    refuse("dt: must be a whole number of nanoseconds >= 1 ns, got %s", repr(dt));
  }
  double n_steps = nearbyint(t_end / dt);
  if (n_steps < 1 || fabs(n_steps * dt - t_end) > 1e-9 * fmax(t_end, 1.0)) {
    refuse("dt: must divide t_end into a whole number of steps, got dt=%s, t_end=%s",
           repr(dt), repr(t_end));
  }
  p->dt_ns = (int64_t)dt_ns;
  p->n_steps = (int64_t)n_steps;
}

static void *allocate(size_t count, size_t size)
{
  void * memory = calloc(count, size);
  if (!memory) {
    fprintf(stderr, "%s: no memory for %zu steps' timing\n", program_name, count);
    exit(1);
  }
  return memory;
}

/* The parameters checked in the Python plant's order, then what only it does refused. */
static void configure(Plant * p)
{
  p->mu = finite_number("mu", false, true);
  p->x = finite_number("x0", false, false);
  p->v = finite_number("v0", false, false);
  time_grid(p);
  const char * integrator = text("integrator");
  if (strcmp(integrator, "rk4") && strcmp(integrator, "dopri5")) {
    refuse("integrator: must be one of rk4, dopri5, got '%s'", integrator);
  }
  finite_number("rtol", true, false);
  finite_number("atol", true, false);
  const char * clock = text("clock");
  if (strcmp(clock, "lockstep") && strcmp(clock, "wall")) {
    refuse("clock: must be one of lockstep, wall, got '%s'", clock);
  }
  p->tick_s = t_of(p, 1) / finite_number("real_time_factor", true, false);
  p->state_bound = finite_number("state_bound", true, false);
  p->step_timeout = finite_number("step_timeout", true, false);
  p->startup_timeout = finite_number("startup_timeout", true, false);
  p->resend_period = finite_number("resend_period", true, false);
  p->wait_for_recorder = declared("wait_for_recorder")->flag;
  p->recorder_timeout = finite_number("recorder_timeout", true, false);
  only("clock", "wall", "the native plant runs on the wall clock only (lockstep: vdp_plant's "
       "plant, the reference)");
  only("integrator", "rk4", "the native plant integrates with rk4 only");
  const char * switches[] = {"active_controller", "switch_at", "standby"};
  for (int i = 0; i < 3; i++) {
    only(switches[i], "", "the native plant runs one controller (switches need vdp_plant's "
         "plant)");
  }
  size_t states = (size_t)p->n_steps + 1;
  p->sent_at = allocate(states, sizeof(double));
  p->latency = allocate(states, sizeof(double));
  p->tick_lag = allocate(states, sizeof(double));
  p->age = allocate(states, sizeof(int64_t));
  p->late = allocate(states, sizeof(bool));
  for (size_t j = 0; j < states; j++) {
    p->sent_at[j] = p->latency[j] = NAN;
  }
  p->held = -1;
}

static void announce(Plant * p)
{
  Text info = {0};
  text_append(&info, "{\"node\": \"/" NODE "\", \"parameters\": {");
  for (size_t i = 0; i < N_PARAMETERS; i++) {
    const Parameter * q = &PARAMETERS[i];
    text_append(&info, "%s\"%s\": ", i ? ", " : "", q->name);
    if (q->kind == DOUBLE) {
      json_float(&info, q->number);
    } else if (q->kind == BOOLEAN) {
      text_append(&info, q->flag ? "true" : "false");
    } else {
      json_string(&info, q->text);
    }
  }
  text_append(&info, "}, \"perturbations\": {}, \"role\": \"plant\", \"steps\": %lld, "
              "\"topics\": [\"/vdp/timing\"], \"version\": \"" VDP_VERSION "\"}",
              (long long)(p->n_steps + 1));
  CHECK(publish_text(&p->info_pub, info.data));
  RCUTILS_LOG_INFO_NAMED(NODE, "configuration: %s", info.data);
  free(info.data);
}

static void create_interfaces(Plant * p)
{
  rcl_node_t * n = &p->node;
  p->clock_pub = publisher(n, MSG(rosgraph_msgs, Clock), "/clock", STEP_QOS);
  p->state_pub = publisher(n, MSG(sensor_msgs, JointState), "/vdp/state", STEP_QOS);
  p->timing_pub = publisher(n, MSG(sensor_msgs, JointState), "/vdp/timing", STEP_QOS);
  p->status_pub = publisher(n, MSG(std_msgs, String), "/vdp/run_status", LATCHED_QOS);
  p->info_pub = publisher(n, MSG(std_msgs, String), "/vdp/run_info", LATCHED_QOS);
  p->stats_pub = publisher(n, MSG(std_msgs, String), "/vdp/run_stats", LATCHED_QOS);
  p->command_sub = subscription(n, MSG(geometry_msgs, WrenchStamped), "/vdp/command", STEP_QOS);
  p->info_sub = subscription(n, MSG(std_msgs, String), "/vdp/run_info", LATCHED_QOS);
  p->desired_sub = subscription(n, MSG(trajectory_msgs, JointTrajectory), "/vdp/desired",
                                STEP_QOS);
  p->progress_sub = subscription(n, MSG(rosgraph_msgs, Clock), "/vdp/recorder_progress",
                                 PROGRESS_QOS);
  p->wait_set = rcl_get_zero_initialized_wait_set();
  CHECK(rcl_wait_set_init(&p->wait_set, 4, 0, 0, 0, 0, 0, &p->context,
                          rcl_get_default_allocator()));
  rosgraph_msgs__msg__Clock__init(&p->clock_msg);
  sensor_msgs__msg__JointState__init(&p->state_msg);
  rosidl_runtime_c__String__Sequence__init(&p->state_msg.name, 1);
  rosidl_runtime_c__String__assign(&p->state_msg.name.data[0], "x");
  rosidl_runtime_c__double__Sequence__init(&p->state_msg.position, 1);
  rosidl_runtime_c__double__Sequence__init(&p->state_msg.velocity, 1);
  rosidl_runtime_c__double__Sequence__init(&p->state_msg.effort, 1);  /* 0 at t_0 */
  sensor_msgs__msg__JointState__init(&p->timing_msg);
  rosidl_runtime_c__String__Sequence__init(&p->timing_msg.name, 4);
  rosidl_runtime_c__double__Sequence__init(&p->timing_msg.position, 4);
  for (int i = 0; i < 4; i++) {
    rosidl_runtime_c__String__assign(&p->timing_msg.name.data[i], TIMING_FIELDS[i]);
  }
}

/* ---- ending the run ------------------------------------------------------------------ */

static void end_run(Plant * p, const char * state);

/* End the run at step k for `what` (plant_node.py's failure_reason): on a fast loop a hung
 * recorder's unacknowledged samples fill a writer's history before recorder_timeout, so a
 * heartbeat two periods late names the recorder; else `else_why` follows `what`. */
static void fail_at_step(Plant * p, const char * what, const char * else_why)
{
  double silent = monotonic_s() - p->recorder_seen;
  p->reason.length = 0;
  if (p->recorder_ready && silent > 2 * PROGRESS_PERIOD_S) {
    text_append(&p->reason, "the recorder stopped answering: no heartbeat from it for %.2g s, "
                "and %s", silent, what);
  } else {
    text_append(&p->reason, "%s%s", what, else_why);
  }
  text_append(&p->reason, "; last step done: %lld", (long long)p->k - 1);
  end_run(p, "failed");
}

/* A failed publish (a reader's history is full: it stopped) ends the run with why, as the
 * Python plant's EndsRunOnFailedPublish does. */
static void publish_step_message(Plant * p, const rcl_publisher_t * pub, const void * msg)
{
  rcl_ret_t ret = rcl_publish(pub, msg, NULL);
  if (ret == RCL_RET_OK) {
    return;
  }
  if (p->status) {  /* the run has ended: its last timings go where they still can */
    rcl_reset_error();
    return;
  }
  char what[1200];
  snprintf(what, sizeof what, "publishing step %lld failed (%s)", (long long)p->k,
           rcl_get_error_string().str);
  rcl_reset_error();
  fail_at_step(p, what, ": a reader of the state stopped acknowledging (the recorder, a "
               "standby controller or a reader of your own)");
}

/* ---- timing.WallClockTiming ---------------------------------------------------------- */

static void timing_published(Plant * p, int64_t k, double now)
{
  if (isnan(p->latency[k]) && k > p->held) {
    p->sent_at[k] = now;
  }
}

/* The command answering state j arrived now: whether it is the newest (the plant holds it). */
static bool timing_arrived(Plant * p, int64_t j, double now)
{
  if (j < 0 || j > p->n_steps || isnan(p->sent_at[j])) {
    return false;  /* a second copy, or an answer to a state never sent */
  }
  p->latency[j] = now - p->sent_at[j];
  p->sent_at[j] = NAN;
  if (j > p->held) {
    p->held = j;
    return true;
  }
  return false;
}

static void publish_timing(Plant * p, int64_t j, const double values[4])
{
  stamp(&p->timing_msg.header.stamp, j * p->dt_ns);
  memcpy(p->timing_msg.position.data, values, 4 * sizeof(double));
  publish_step_message(p, &p->timing_pub, &p->timing_msg);
}

/* The timing of every step whose command has arrived or never will, in step order. */
static void report_timing(Plant * p, bool final)
{
  while (p->reported < p->ticked && (final || !p->status)) {
    int64_t k = p->reported;
    if (isnan(p->latency[k])) {
      if (!final && p->held <= k) {
        break;
      }
      p->sent_at[k] = NAN;  /* its command never comes: latency NaN */
    }
    p->reported++;
    double values[4] = {(double)p->age[k], p->latency[k], p->late[k] ? 1.0 : 0.0,
                        p->tick_lag[k]};
    publish_timing(p, k + 1, values);
  }
}

/* ---- the summary (timing.timing_summary) ---------------------------------------- */

typedef struct {
  double late_share, latency_max_s, latency_p50_s, latency_p99_s, pace, tick_lag_max_s,
    tick_lag_p99_s;
  size_t late_steps, longest_late_run, timed_steps, unanswered;
} Summary;

static Summary summarise(const Plant * p)
{
  Summary s = {0};
  size_t n = (size_t)p->reported, arrived = 0, run = 0;
  double * latency = allocate(n + 1, sizeof(double)), * lag = allocate(n + 1, sizeof(double));
  for (size_t k = 0; k < n; k++) {
    if (!isnan(p->latency[k])) {
      latency[arrived++] = p->latency[k];
    }
    lag[k] = p->tick_lag[k];
    s.late_steps += p->late[k];
    run = p->late[k] ? run + 1 : 0;
    s.longest_late_run = run > s.longest_late_run ? run : s.longest_late_run;
  }
  double scheduled = (double)n * p->tick_s, last_lag = n ? lag[n - 1] : 0.0;
  s.pace = scheduled ? scheduled / (scheduled + fmax(last_lag, 0.0)) : 1.0;
  sort_values(latency, arrived);
  sort_values(lag, n);
  s.timed_steps = n;
  s.unanswered = n - arrived;
  s.late_share = n ? (double)s.late_steps / (double)n : 0.0;
  s.latency_max_s = arrived ? latency[arrived - 1] : NAN;
  s.latency_p50_s = percentile(latency, arrived, 50);
  s.latency_p99_s = percentile(latency, arrived, 99);
  s.tick_lag_max_s = n ? lag[n - 1] : NAN;
  s.tick_lag_p99_s = percentile(lag, n, 99);
  free(latency);
  free(lag);
  return s;
}

static void json_key_float(Text * text, const char * key, double value)
{
  text_append(text, ", \"%s\": ", key);
  json_float(text, value);
}

/* The run's wall-clock timings, once, for the recorder's metadata (RunStats, sorted keys). */
static void publish_stats(Plant * p)
{
  Summary s = summarise(p);
  Text stats = {0};
  struct timespec now;
  clock_gettime(CLOCK_REALTIME, &now);
  struct sched_param priority;
  sched_getparam(0, &priority);
  text_append(&stats, "{\"clock\": \"wall\", \"clock_ns\": %lld",
              (long long)now.tv_sec * NS_PER_S + now.tv_nsec);
  json_key_float(&stats, "late_share", s.late_share);
  text_append(&stats, ", \"late_steps\": %zu", s.late_steps);
  json_key_float(&stats, "latency_max_s", s.latency_max_s);
  json_key_float(&stats, "latency_p50_s", s.latency_p50_s);
  json_key_float(&stats, "latency_p99_s", s.latency_p99_s);
  text_append(&stats, ", \"longest_late_run\": %zu", s.longest_late_run);
  json_key_float(&stats, "loop_wall_s", p->loop_s);
  text_append(&stats, ", \"node\": \"/" NODE "\"");
  json_key_float(&stats, "pace", s.pace);
  text_append(&stats, ", \"role\": \"plant\", \"rt_priority\": %d, \"steps\": %lld",
              priority.sched_priority, (long long)p->k + 1);
  json_key_float(&stats, "tick_lag_max_s", s.tick_lag_max_s);
  json_key_float(&stats, "tick_lag_p99_s", s.tick_lag_p99_s);
  text_append(&stats, ", \"timed_steps\": %zu, \"unanswered\": %zu}", s.timed_steps,
              s.unanswered);
  CHECK(publish_text(&p->stats_pub, stats.data));
  rcl_ret_t acked = rcl_publisher_wait_for_all_acked(&p->stats_pub, RCL_S_TO_NS(STATS_ACK_S));
  if (acked != RCL_RET_OK && acked != RCL_RET_TIMEOUT) {
    RELEASE(acked);
  }
  free(stats.data);
}

/* Announce the end of the run; the loop then stops. */
static void end_run(Plant * p, const char * state)
{
  p->status = state;
  p->loop_s = monotonic_s() - p->loop_started;
  report_timing(p, true);  /* a reader that stopped takes no more: what it can */
  if (strcmp(state, "finished") == 0) {
    publish_stats(p);
  }
  Text status = {0};
  text_append(&status, "{\"commands\": %lld, \"reason\": ", (long long)p->held + 1);
  json_string(&status, p->reason.data ? p->reason.data : "");
  text_append(&status, ", \"state\": \"%s\", \"steps\": %lld, \"t\": ", state,
              (long long)p->k + 1);
  json_float(&status, t_of(p, p->k));
  text_append(&status, "}");
  rcl_ret_t ret = publish_text(&p->status_pub, status.data);
  if (ret != RCL_RET_OK) {
    RELEASE(ret);
  }
  free(status.data);
}

/* ---- the loop ------------------------------------------------------------------------ */

/* Write and send state k (again, for a resend during the handshake): /clock, then the state. */
static void publish_state(Plant * p)
{
  int64_t ns = p->k * p->dt_ns;
  stamp(&p->clock_msg.clock, ns);
  stamp(&p->state_msg.header.stamp, ns);
  p->state_msg.position.data[0] = p->x;
  p->state_msg.velocity.data[0] = p->v;
  publish_step_message(p, &p->clock_pub, &p->clock_msg);
  if (p->status) {
    return;
  }
  publish_step_message(p, &p->state_pub, &p->state_msg);
  if (p->status) {
    return;
  }
  timing_published(p, p->k, monotonic_s());
  if (p->k == 0) {  /* the handshake's placeholder: every recorded topic has step 0 */
    double placeholder[4] = {0.0, NAN, 0.0, 0.0};
    publish_timing(p, 0, placeholder);
  }
}

static void fail(Plant * p, const char * format, ...) __attribute__((format(printf, 2, 3)));
static void fail(Plant * p, const char * format, ...)
{
  va_list args;
  va_start(args, format);
  char line[1024];
  vsnprintf(line, sizeof line, format, args);
  va_end(args);
  p->reason.length = 0;
  text_append(&p->reason, "%s", line);
  end_run(p, "failed");
}

/* Hold `force` over step k to state k+1, and send it; or end the run there. */
static void advance(Plant * p, double force)
{
  if (p->k == p->n_steps) {
    end_run(p, "finished");
    return;
  }
  double x = p->x, v = p->v;
  rk4_step(&x, &v, force, p->mu, t_of(p, 1));
  p->state_msg.effort.data[0] = force;  /* of the step to the next state */
  if (!isfinite(x) || !isfinite(v) || fmax(fabs(x), fabs(v)) > p->state_bound) {
    p->reason.length = 0;
    char t[32];
    snprintf(t, sizeof t, "%.6g", t_of(p, p->k + 1));
    text_append(&p->reason, "diverged at t=%s: x=%s, dx/dt=%s (state_bound %g)", t, repr(x),
                repr(v), p->state_bound);
    end_run(p, "diverged");
    return;
  }
  p->k++;
  p->x = x;
  p->v = v;
  publish_state(p);
}

static void leave_handshake(Plant * p)
{
  p->handshake_done = true;
  p->loop_started = p->last_progress = monotonic_s();
  RELEASE(rcl_subscription_fini(&p->desired_sub, &p->node));
}

static bool peers_ready(const Plant * p) { return p->recorder_ready; }

/* The first command for t_0 ends the handshake, as in lockstep; later ones are held. */
static void on_command(Plant * p, const geometry_msgs__msg__WrenchStamped * msg, double now)
{
  int64_t ns = (int64_t)msg->header.stamp.sec * NS_PER_S + msg->header.stamp.nanosec;
  if (ns % p->dt_ns || !timing_arrived(p, ns / p->dt_ns, now)) {
    return;  /* off the grid, a second copy or an older command */
  }
  p->held_force = msg->wrench.force.x;
  p->last_progress = now;
  if (!p->handshake_done) {
    p->pending_force = p->held_force;
    p->has_pending = true;
    if (peers_ready(p)) {
      leave_handshake(p);
    }
  } else {
    report_timing(p, false);
  }
}

/* The "role" of a run info's JSON object, into `role`. */
static void role_of(const char * json, char * role, size_t size)
{
  role[0] = '\0';
  const char * key = strstr(json, "\"role\"");
  const char * quote = key ? strchr(key + 6, '"') : NULL;
  const char * end = quote ? strchr(quote + 1, '"') : NULL;
  if (end && (size_t)(end - quote - 1) < size) {
    memcpy(role, quote + 1, (size_t)(end - quote - 1));
    role[end - quote - 1] = '\0';
  }
}

static void on_run_info(Plant * p, const char * json, double now)
{
  char role[32];
  role_of(json, role, sizeof role);
  if (strcmp(role, "recorder") == 0) {
    p->recorder_ready = true;
    p->recorder_seen = now;
  } else if (strcmp(role, "controller") == 0) {
    p->controller_announced = true;
  }
  if (!p->handshake_done && p->has_pending && !p->status && peers_ready(p)) {
    leave_handshake(p);
  }
}

/* Step k now, with whatever command is held. */
static void on_tick(Plant * p, double now)
{
  double lag = now - p->loop_started - (double)(p->k + 1) * p->tick_s;
  if (p->k < p->n_steps) {  /* else the last state's command has had its period */
    p->age[p->k] = p->k - p->held;
    p->late[p->k] = p->held != p->k;
    p->tick_lag[p->k] = lag;
    p->ticked = p->k + 1;
  }
  advance(p, p->held_force);
  if (!p->status) {
    report_timing(p, false);
  }
}

/* What a run that never left step 0 waited for, the real cause first. */
static void startup_gaps(const Plant * p, Text * gaps)
{
  const char * unsent[3];
  int n = 0;
  if (!p->has_pending) unsent[n++] = "no command for t=0";
  if (!p->controller_announced) unsent[n++] = "no run info with role controller";
  if (!p->desired_at_0) unsent[n++] = "no /vdp/desired for t=0";
  if (n) {
    text_append(gaps, "controller (");
    for (int i = 0; i < n; i++) {
      text_append(gaps, "%s%s", i ? ", " : "", unsent[i]);
    }
    text_append(gaps, ")");
  }
  if (!p->recorder_ready) {
    text_append(gaps, "%srecorder (no run info)", n ? " and " : "");
  }
}

static void on_watchdog(Plant * p, double now)
{
  if (!p->handshake_done) {
    if (now - p->started > p->startup_timeout) {
      Text gaps = {0};
      startup_gaps(p, &gaps);
      fail(p, "no peers after %g s: missing %s", p->startup_timeout, gaps.data);
      free(gaps.data);
    } else {
      publish_state(p);  /* state 0 until every peer has it */
    }
  } else if (p->recorder_ready && now - p->recorder_seen > p->recorder_timeout) {
    fail(p, "the recorder stopped answering: no heartbeat from it for %g s; last step done: "
         "%lld", p->recorder_timeout, (long long)p->k - 1);
  } else if (now - p->last_progress > p->step_timeout) {
    char what[160];
    snprintf(what, sizeof what, "no command from the controller for step %lld t=%.6g within "
             "%g s", (long long)p->k, t_of(p, p->k), p->step_timeout);
    fail_at_step(p, what, "");
  }
}

/* Take what has come, until `until` on the steady clock at the latest. */
static void wait_until(Plant * p, double until, geometry_msgs__msg__WrenchStamped * command,
                       std_msgs__msg__String * text_msg, void * scratch)
{
  CHECK(rcl_wait_set_clear(&p->wait_set));
  CHECK(rcl_wait_set_add_subscription(&p->wait_set, &p->command_sub, NULL));
  CHECK(rcl_wait_set_add_subscription(&p->wait_set, &p->info_sub, NULL));
  CHECK(rcl_wait_set_add_subscription(&p->wait_set, &p->progress_sub, NULL));
  if (!p->handshake_done) {
    CHECK(rcl_wait_set_add_subscription(&p->wait_set, &p->desired_sub, NULL));
  }
  double left = until - monotonic_s();
  rcl_ret_t waited = rcl_wait(&p->wait_set, left > 0 ? (int64_t)(left * 1e9) : 0);
  if (waited != RCL_RET_TIMEOUT) {
    CHECK(waited);
  }
  while (!p->status && rcl_take(&p->command_sub, command, NULL, NULL) == RCL_RET_OK) {
    on_command(p, command, monotonic_s());
  }
  while (!p->status && rcl_take(&p->info_sub, text_msg, NULL, NULL) == RCL_RET_OK) {
    on_run_info(p, text_msg->data.data, monotonic_s());
  }
  rosgraph_msgs__msg__Clock progress;
  while (rcl_take(&p->progress_sub, &progress, NULL, NULL) == RCL_RET_OK) {
    p->recorder_seen = monotonic_s();
  }
  if (!p->handshake_done) {
    trajectory_msgs__msg__JointTrajectory * desired = scratch;
    while (rcl_take(&p->desired_sub, desired, NULL, NULL) == RCL_RET_OK) {
      if (desired->header.stamp.sec == 0 && desired->header.stamp.nanosec == 0) {
        p->desired_at_0 = true;
      }
    }
  }
}

static int run(Plant * p)
{
  geometry_msgs__msg__WrenchStamped * command = geometry_msgs__msg__WrenchStamped__create();
  std_msgs__msg__String * text_msg = std_msgs__msg__String__create();
  trajectory_msgs__msg__JointTrajectory * desired = trajectory_msgs__msg__JointTrajectory__create();
  p->started = p->last_progress = monotonic_s();
  p->recorder_seen = INFINITY;
  p->recorder_ready = !p->wait_for_recorder;
  publish_state(p);
  double next_watchdog = p->started + p->resend_period;
  while (!p->status && !interrupted) {
    double tick = p->handshake_done ? p->loop_started + (double)(p->k + 1) * p->tick_s
                                    : INFINITY;
    wait_until(p, fmin(tick, next_watchdog), command, text_msg, desired);
    double now = monotonic_s();
    if (!p->status && p->handshake_done && now >= p->loop_started + (double)(p->k + 1) * p->tick_s) {
      on_tick(p, now);
    }
    if (!p->status && now >= next_watchdog) {
      on_watchdog(p, now);
      next_watchdog = now + p->resend_period;
    }
  }
  geometry_msgs__msg__WrenchStamped__destroy(command);
  std_msgs__msg__String__destroy(text_msg);
  trajectory_msgs__msg__JointTrajectory__destroy(desired);
  if (!p->status) {
    RCUTILS_LOG_WARN_NAMED(NODE, "stopped before the end of the run: %lld steps done",
                           (long long)p->k);
    return 130;
  }
  return strcmp(p->status, "finished") == 0 ? 0 : 1;
}

/* Let every reader get what was published (a participant that goes away drops what its
 * reliable writers still hold), `timeout_s` in all: a dead reader never acknowledges. */
static void finish(Plant * p, double timeout_s)
{
  const rcl_publisher_t * pubs[] = {&p->clock_pub, &p->state_pub, &p->timing_pub,
                                    &p->status_pub, &p->info_pub, &p->stats_pub};
  double deadline = monotonic_s() + timeout_s;
  for (int i = 0; i < 6; i++) {
    double left = fmax(0.0, deadline - monotonic_s());
    rcl_ret_t acked = rcl_publisher_wait_for_all_acked(pubs[i], (int64_t)(left * 1e9));
    if (acked != RCL_RET_OK && acked != RCL_RET_TIMEOUT) {
      RELEASE(acked);
    }
  }
  RELEASE(rcl_node_fini(&p->node));
  RELEASE(rcl_shutdown(&p->context));
}

int main(int argc, char ** argv)
{
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  static Plant p;
  context_start(&p.context, argc, argv);
  rcl_params_t * params = NULL;
  CHECK(rcl_arguments_get_param_overrides(&p.context.global_arguments, &params));
  read_overrides(params);
  configure(&p);  /* refusals end it here, before DDS has a participant */
  node_start(&p.context, &p.node, NODE);
  create_interfaces(&p);
  announce(&p);
  int code = run(&p);
  if (code == 0) {
    RCUTILS_LOG_INFO_NAMED(NODE, "finished: %lld states, t_end=%g, %.0f steps/s from step 0",
                           (long long)p.k + 1, t_of(&p, p.k), (double)p.n_steps / p.loop_s);
  } else if (code == 1) {
    RCUTILS_LOG_ERROR_NAMED(NODE, "%s with %lld steps done: %s", p.status, (long long)p.k,
                            p.reason.data ? p.reason.data : "");
  }
  finish(&p, code == 0 ? ACK_TIMEOUT_S : FAILED_ACK_TIMEOUT_S);
  if (params) {
    rcl_yaml_node_struct_fini(params);
  }
  return code;
}
