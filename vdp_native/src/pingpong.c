/* The bench's native baseline: the bare round trip of a state (sensor_msgs/JointState)
 * out and a command (geometry_msgs/WrenchStamped) back over rcl, with the loop's step QoS
 * (reliable, keep all, volatile), as the Python ping-pong of scripts/bench.py measures it
 * over rclpy.  `pingpong pong` answers every state on /bench/state with a command on
 * /bench/command until it is terminated; `pingpong ping N` sends a state, waits for the
 * command, N times after a warm-up of 20, and prints the mean round trip in seconds. */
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

static int ping(int argc, char ** argv, long round_trips)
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
      started = monotonic_s();
    }
    state->position.data[0] = (double)n;
    CHECK(rcl_publish(&e.publisher, state, NULL));
    while (!take(&e, command, RCL_S_TO_NS(1)) && !stopped) {}
    n++;
  }
  double seconds = monotonic_s() - started;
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
