/* The bench's native baseline: the bare round trip of a state (sensor_msgs/JointState)
 * out and a command (geometry_msgs/WrenchStamped) back over rcl, with the loop's step QoS
 * (reliable, keep all, volatile), as the Python ping-pong of scripts/bench.py measures it
 * over rclpy.  `pingpong pong` answers every state on /bench/state with a command on
 * /bench/command until it is terminated; `pingpong ping N` sends a state, waits for the
 * command, N times after a warm-up of 20, and prints the mean round trip in seconds. */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <rcl/error_handling.h>
#include <rcl/rcl.h>
#include <rosidl_runtime_c/primitives_sequence_functions.h>
#include <rosidl_runtime_c/string_functions.h>
#include <geometry_msgs/msg/wrench_stamped.h>
#include <sensor_msgs/msg/joint_state.h>

#define WARMUP 20
#define CHECK(call) do { if ((call) != RCL_RET_OK) { \
  fprintf(stderr, "pingpong: %s failed: %s\n", #call, rcl_get_error_string().str); \
  exit(1); } } while (0)
/* At the end: a failure to release is reported, and the rest is still released. */
#define RELEASE(call) do { if ((call) != RCL_RET_OK) { \
  fprintf(stderr, "pingpong: %s failed: %s\n", #call, rcl_get_error_string().str); \
  rcl_reset_error(); } } while (0)

static volatile sig_atomic_t stopped = 0;
static void on_signal(int signum) { (void)signum; stopped = 1; }

static double now_s(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static const rmw_qos_profile_t STEP_QOS = {
  RMW_QOS_POLICY_HISTORY_KEEP_ALL, 0, RMW_QOS_POLICY_RELIABILITY_RELIABLE,
  RMW_QOS_POLICY_DURABILITY_VOLATILE, RMW_QOS_DEADLINE_DEFAULT, RMW_QOS_LIFESPAN_DEFAULT,
  RMW_QOS_POLICY_LIVELINESS_SYSTEM_DEFAULT, RMW_QOS_LIVELINESS_LEASE_DURATION_DEFAULT, false};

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
  rcl_allocator_t allocator = rcl_get_default_allocator();
  rcl_init_options_t options = rcl_get_zero_initialized_init_options();
  CHECK(rcl_init_options_init(&options, allocator));
  e->context = rcl_get_zero_initialized_context();
  CHECK(rcl_init(argc, (const char * const *)argv, &options, &e->context));
  e->node = rcl_get_zero_initialized_node();
  rcl_node_options_t node_options = rcl_node_get_default_options();
  CHECK(rcl_node_init(&e->node, name, "", &e->context, &node_options));
  e->publisher = rcl_get_zero_initialized_publisher();
  rcl_publisher_options_t publisher_options = rcl_publisher_get_default_options();
  publisher_options.qos = STEP_QOS;
  CHECK(rcl_publisher_init(&e->publisher, &e->node, out_type, out, &publisher_options));
  e->subscription = rcl_get_zero_initialized_subscription();
  rcl_subscription_options_t subscription_options = rcl_subscription_get_default_options();
  subscription_options.qos = STEP_QOS;
  CHECK(rcl_subscription_init(&e->subscription, &e->node, in_type, in,
                              &subscription_options));
  e->wait_set = rcl_get_zero_initialized_wait_set();
  CHECK(rcl_wait_set_init(&e->wait_set, 1, 0, 0, 0, 0, 0, &e->context, allocator));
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
                ROSIDL_GET_MSG_TYPE_SUPPORT(geometry_msgs, msg, WrenchStamped), "/bench/command",
                ROSIDL_GET_MSG_TYPE_SUPPORT(sensor_msgs, msg, JointState), "/bench/state");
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

static int ping(int argc, char ** argv, long round_trips)
{
  Endpoint e;
  endpoint_init(&e, argc, argv, "bench_ping_native",
                ROSIDL_GET_MSG_TYPE_SUPPORT(sensor_msgs, msg, JointState), "/bench/state",
                ROSIDL_GET_MSG_TYPE_SUPPORT(geometry_msgs, msg, WrenchStamped), "/bench/command");
  sensor_msgs__msg__JointState * state = sensor_msgs__msg__JointState__create();
  rosidl_runtime_c__String__Sequence__init(&state->name, 1);
  rosidl_runtime_c__String__assign(&state->name.data[0], "x");
  rosidl_runtime_c__double__Sequence__init(&state->position, 1);
  rosidl_runtime_c__double__Sequence__init(&state->velocity, 1);
  geometry_msgs__msg__WrenchStamped * command = geometry_msgs__msg__WrenchStamped__create();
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
  double started = 0.0;
  for (long n = 1; n < WARMUP + round_trips && !stopped; ) {
    if (n == WARMUP) {
      started = now_s();
    }
    state->position.data[0] = (double)n;
    CHECK(rcl_publish(&e.publisher, state, NULL));
    while (!take(&e, command, RCL_S_TO_NS(1)) && !stopped) {}
    n++;
  }
  double seconds = now_s() - started;
  sensor_msgs__msg__JointState__destroy(state);
  geometry_msgs__msg__WrenchStamped__destroy(command);
  endpoint_fini(&e);
  if (stopped) {
    return 130;
  }
  printf("%.9f\n", seconds / (double)round_trips);
  return 0;
}

int main(int argc, char ** argv)
{
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  if (argc >= 2 && strcmp(argv[1], "pong") == 0) {
    return pong(argc, argv);
  }
  if (argc >= 3 && strcmp(argv[1], "ping") == 0 && atol(argv[2]) > 0) {
    return ping(argc, argv, atol(argv[2]));
  }
  fprintf(stderr, "usage: pingpong pong | pingpong ping N (N > 0 round trips)\n");
  return 2;
}
