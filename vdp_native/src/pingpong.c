/* The bench's native baseline: the bare round trip of a state (sensor_msgs/JointState)
 * out and a command (geometry_msgs/WrenchStamped) back over rcl, with the loop's step QoS
 * (reliable, keep all, volatile), as the Python ping-pong of scripts/bench.py measures it
 * over rclpy.  `pingpong pong` answers every state on /bench/state with a command on
 * /bench/command until it is terminated; `pingpong ping N [PERIOD_S]` sends a state, waits
 * for the command, N times after a warm-up of 20, and prints the round trips' mean, p50,
 * p99 and max in seconds, and the share of them longer than the period.  Without a period each state goes as soon as the last answer is
 * in; with one, each goes at its tick on the steady clock, as the plant's states go on the
 * wall clock, so both ends sleep between exchanges: its p99 is a wall-clock loop's floor
 * (two processes, one exchange a tick, no executor, no recorder). */
#include <math.h>
#include <signal.h>
#include <string.h>
#include <time.h>

#include <rosidl_runtime_c/primitives_sequence_functions.h>
#include <rosidl_runtime_c/string_functions.h>
#include <geometry_msgs/msg/wrench_stamped.h>
#include <sensor_msgs/msg/joint_state.h>

#include "rcl_node.h"

const char * program_name = "pingpong";

#define WARMUP 20

static volatile sig_atomic_t stopped = 0;
static void on_signal(int signum) { (void)signum; stopped = 1; }

typedef struct {
  rcl_context_t context;
  rcl_node_t node;
  rcl_publisher_t publisher;
  rcl_subscription_t subscription;
  rcl_wait_set_t wait_set;
} Endpoint;

/* A node publishing `out_type` on `out` and taking `in_type` from `in`. */
static void endpoint_init(Endpoint * e, int argc, char ** argv, const char * name,
                          const rosidl_message_type_support_t * out_type, const char * out,
                          const rosidl_message_type_support_t * in_type, const char * in)
{
  context_start(&e->context, argc, argv);
  node_start(&e->context, &e->node, name);
  e->publisher = publisher(&e->node, out_type, out, STEP_QOS);
  e->subscription = subscription(&e->node, in_type, in, STEP_QOS);
  e->wait_set = rcl_get_zero_initialized_wait_set();
  CHECK(rcl_wait_set_init(&e->wait_set, 1, 0, 0, 0, 0, 0, &e->context,
                          rcl_get_default_allocator()));
}

/* Waits up to `timeout_ns` for a message and takes it into `message`: 1 if one came. */
static int take(Endpoint * e, void * message, int64_t timeout_ns)
{
  CHECK(rcl_wait_set_clear(&e->wait_set));
  CHECK(rcl_wait_set_add_subscription(&e->wait_set, &e->subscription, NULL));
  rcl_ret_t ret = rcl_wait(&e->wait_set, timeout_ns);
  if (ret == RCL_RET_TIMEOUT) {
    return 0;
  }
  CHECK(ret);
  ret = rcl_take(&e->subscription, message, NULL, NULL);
  if (ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED) {
    return 0;
  }
  CHECK(ret);
  return 1;
}

static void endpoint_fini(Endpoint * e)
{
  RELEASE(rcl_wait_set_fini(&e->wait_set));
  RELEASE(rcl_subscription_fini(&e->subscription, &e->node));
  RELEASE(rcl_publisher_fini(&e->publisher, &e->node));
  RELEASE(rcl_node_fini(&e->node));
  RELEASE(rcl_shutdown(&e->context));
}

static int pong(int argc, char ** argv)
{
  Endpoint e;
  endpoint_init(&e, argc, argv, "bench_pong_native",
                MSG(geometry_msgs, WrenchStamped), "/bench/command",
                MSG(sensor_msgs, JointState), "/bench/state");
  sensor_msgs__msg__JointState * state = sensor_msgs__msg__JointState__create();
  geometry_msgs__msg__WrenchStamped * reply = geometry_msgs__msg__WrenchStamped__create();
  while (!stopped) {
    if (take(&e, state, RCL_MS_TO_NS(500))) {
      CHECK(rcl_publish(&e.publisher, reply, NULL));
    }
  }
  sensor_msgs__msg__JointState__destroy(state);
  geometry_msgs__msg__WrenchStamped__destroy(reply);
  endpoint_fini(&e);
  return 0;
}

/* Sleeps until `deadline` on the steady clock (now if it has passed). */
static void sleep_until(double deadline)
{
  struct timespec at = {(time_t)deadline, (long)((deadline - (double)(time_t)deadline) * 1e9)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, NULL) != 0 && !stopped) {}
}

/* A round trip longer than the period is a wall-clock loop's late step: its answer was not
 * in by the next tick. */
static void print_round_trips(double * seconds, long n, double period_s)
{
  double total = 0.0;
  long late = 0;
  for (long i = 0; i < n; i++) {
    total += seconds[i];
    late += period_s > 0.0 && seconds[i] > period_s;
  }
  sort_values(seconds, (size_t)n);
  printf("%.9f %.9f %.9f %.9f %.6f\n", total / (double)n, percentile(seconds, (size_t)n, 50),
         percentile(seconds, (size_t)n, 99), seconds[n - 1], (double)late / (double)n);
}

static int ping(int argc, char ** argv, long round_trips, double period_s)
{
  Endpoint e;
  endpoint_init(&e, argc, argv, "bench_ping_native",
                MSG(sensor_msgs, JointState), "/bench/state",
                MSG(geometry_msgs, WrenchStamped), "/bench/command");
  sensor_msgs__msg__JointState * state = sensor_msgs__msg__JointState__create();
  rosidl_runtime_c__String__Sequence__init(&state->name, 1);
  rosidl_runtime_c__String__assign(&state->name.data[0], "x");
  rosidl_runtime_c__double__Sequence__init(&state->position, 1);
  rosidl_runtime_c__double__Sequence__init(&state->velocity, 1);
  geometry_msgs__msg__WrenchStamped * command = geometry_msgs__msg__WrenchStamped__create();
  double * seconds = calloc((size_t)round_trips, sizeof(double));
  size_t matched = 0;
  while (matched < 1 && !stopped) {
    CHECK(rcl_publisher_get_subscription_count(&e.publisher, &matched));
    struct timespec pause = {0, 10000000};
    nanosleep(&pause, NULL);
  }
  /* The first state may be lost to discovery: resend it until the first answer only,
   * so that exactly one exchange is ever in flight. */
  do {
    CHECK(rcl_publish(&e.publisher, state, NULL));
  } while (!take(&e, command, RCL_MS_TO_NS(200)) && !stopped);
  double tick = monotonic_s();
  for (long n = 1; n < WARMUP + round_trips && !stopped; n++) {
    if (period_s > 0.0) {
      tick += period_s;
      sleep_until(tick);
    }
    state->position.data[0] = (double)n;
    double sent = monotonic_s();
    CHECK(rcl_publish(&e.publisher, state, NULL));
    while (!take(&e, command, RCL_S_TO_NS(1)) && !stopped) {}
    if (n >= WARMUP) {
      seconds[n - WARMUP] = monotonic_s() - sent;
    }
  }
  sensor_msgs__msg__JointState__destroy(state);
  geometry_msgs__msg__WrenchStamped__destroy(command);
  endpoint_fini(&e);
  if (stopped) {
    free(seconds);
    return 130;
  }
  print_round_trips(seconds, round_trips, period_s);
  free(seconds);
  return 0;
}

int main(int argc, char ** argv)
{
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  if (argc >= 2 && strcmp(argv[1], "pong") == 0) {
    return pong(argc, argv);
  }
  /* rcl takes its own arguments after --ros-args: a period is the one word before them. */
  int words = argc;
  for (int i = 1; i < argc; i++) {
    if (strcmp(argv[i], "--ros-args") == 0) {
      words = i;
      break;
    }
  }
  char * end = NULL;
  long round_trips = words >= 3 ? strtol(argv[2], &end, 10) : 0;
  bool whole = end && *end == '\0';
  double period_s = words == 4 ? strtod(argv[3], &end) : 0.0;
  bool period_read = words == 3 || (words == 4 && *end == '\0' && isfinite(period_s));
  if (words >= 3 && words <= 4 && strcmp(argv[1], "ping") == 0 && whole && round_trips > 0
      && period_read && period_s >= 0.0) {
    return ping(argc, argv, round_trips, period_s);
  }
  fprintf(stderr, "usage: pingpong pong | pingpong ping N [PERIOD_S] (N > 0 round trips, "
          "PERIOD_S >= 0 seconds from one state to the next, 0: none)\n");
  return 2;
}
