/* The paper's C law as a node on rcl, the ROS 2 C client library, speaking the loop's
 * contract (docs/protocol.md) with none of the project's code: the page's second example.
 * Parameters: -p mu:=M -p lam:=L (as the launcher passes them to a controller's command). */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <rcl/error_handling.h>
#include <rcl/rcl.h>
#include <rcl_yaml_param_parser/parser.h>
#include <rosidl_runtime_c/primitives_sequence_functions.h>
#include <rosidl_runtime_c/string_functions.h>
#include <geometry_msgs/msg/wrench_stamped.h>
#include <sensor_msgs/msg/joint_state.h>
#include <std_msgs/msg/string.h>
#include <trajectory_msgs/msg/joint_trajectory.h>
#include <trajectory_msgs/msg/joint_trajectory_point.h>

#define NAME "native_controller"
#define CHECK(call) do { if ((call) != RCL_RET_OK) { \
  fprintf(stderr, NAME ": %s failed: %s\n", #call, rcl_get_error_string().str); \
  exit(1); } } while (0)
/* At the end: a failure is reported, and the rest is still done. */
#define RELEASE(call) do { if ((call) != RCL_RET_OK) { \
  fprintf(stderr, NAME ": %s failed: %s\n", #call, rcl_get_error_string().str); \
  rcl_reset_error(); } } while (0)
#define MSG(package, type) ROSIDL_GET_MSG_TYPE_SUPPORT(package, msg, type)

static const double KP = -2.68179283050743, KD = -0.41421356237309404;
static const double PLANT_TIMEOUT_S = 6.0;  /* on the steady clock, after the first state */
static const rmw_qos_profile_t STEP = {  /* reliable, keep all, volatile */
  RMW_QOS_POLICY_HISTORY_KEEP_ALL, 0, RMW_QOS_POLICY_RELIABILITY_RELIABLE,
  RMW_QOS_POLICY_DURABILITY_VOLATILE, RMW_QOS_DEADLINE_DEFAULT, RMW_QOS_LIFESPAN_DEFAULT,
  RMW_QOS_POLICY_LIVELINESS_SYSTEM_DEFAULT, RMW_QOS_LIVELINESS_LEASE_DURATION_DEFAULT, false};
static const rmw_qos_profile_t LATCHED = {  /* reliable, keep last 16, transient local */
  RMW_QOS_POLICY_HISTORY_KEEP_LAST, 16, RMW_QOS_POLICY_RELIABILITY_RELIABLE,
  RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL, RMW_QOS_DEADLINE_DEFAULT,
  RMW_QOS_LIFESPAN_DEFAULT, RMW_QOS_POLICY_LIVELINESS_SYSTEM_DEFAULT,
  RMW_QOS_LIVELINESS_LEASE_DURATION_DEFAULT, false};

static volatile sig_atomic_t interrupted = 0;
static void on_signal(int signum) { (void)signum; interrupted = 1; }

typedef struct {
  rcl_context_t context;
  rcl_node_t node;
  rcl_publisher_t desired_pub, command_pub, info_pub, stats_pub;
  rcl_subscription_t state_sub, status_sub;
  rcl_wait_set_t wait_set;
  double mu, lam;
  /* the answer to the latest state, kept so that a resent state gets the same messages */
  trajectory_msgs__msg__JointTrajectory * desired;
  geometry_msgs__msg__WrenchStamped * command;
  int64_t answered_ns, steps;
  double compute_s, last_state_s;
} Controller;

static double monotonic_s(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static rcl_publisher_t publisher(rcl_node_t * node, const rosidl_message_type_support_t * type,
                                 const char * topic, rmw_qos_profile_t qos)
{
  rcl_publisher_t pub = rcl_get_zero_initialized_publisher();
  rcl_publisher_options_t options = rcl_publisher_get_default_options();
  options.qos = qos;
  CHECK(rcl_publisher_init(&pub, node, type, topic, &options));
  return pub;
}

static rcl_subscription_t subscription(rcl_node_t * node,
                                       const rosidl_message_type_support_t * type,
                                       const char * topic, rmw_qos_profile_t qos)
{
  rcl_subscription_t sub = rcl_get_zero_initialized_subscription();
  rcl_subscription_options_t options = rcl_subscription_get_default_options();
  options.qos = qos;
  CHECK(rcl_subscription_init(&sub, node, type, topic, &options));
  return sub;
}

/* A double parameter given as -p name:=value (an integer is taken too), else `fallback`. */
static double parameter(rcl_context_t * context, const char * name, double fallback)
{
  rcl_params_t * params = NULL;
  CHECK(rcl_arguments_get_param_overrides(&context->global_arguments, &params));
  rcl_variant_t * value = params ? rcl_yaml_node_struct_get("/**", name, params) : NULL;
  double result = fallback;
  if (value && value->double_value) {
    result = *value->double_value;
  } else if (value && value->integer_value) {
    result = (double)*value->integer_value;
  }
  if (params) {
    rcl_yaml_node_struct_fini(params);
  }
  return result;
}

/* `value` as Python's json writes a float: the shortest digits that read back the same,
 * with a decimal point (1.0, not 1). */
static const char * json_float(char * text, size_t size, double value)
{
  for (int digits = 1; digits <= 17; digits++) {
    snprintf(text, size, "%.*g", digits, value);
    if (strtod(text, NULL) == value) {
      break;
    }
  }
  if (!strpbrk(text, ".eni")) {
    strncat(text, ".0", size - strlen(text) - 1);
  }
  return text;
}

static void publish_json(const rcl_publisher_t * pub, const char * json)
{
  std_msgs__msg__String message;
  std_msgs__msg__String__init(&message);
  rosidl_runtime_c__String__assign(&message.data, json);
  CHECK(rcl_publish(pub, &message, NULL));
  std_msgs__msg__String__fini(&message);
}

static void publish_run_info(Controller * c)
{
  char text[512], mu[32], lam[32], kp[32], kd[32];
  snprintf(text, sizeof text, "{\"role\": \"controller\", \"node\": \"/" NAME "\", "
           "\"version\": \"1.0\", \"controller\": \"native_c\", \"parameters\": "
           "{\"mu\": %s, \"lam\": %s}, \"resolved_gains\": {\"kp\": %s, \"kd\": %s}}",
           json_float(mu, sizeof mu, c->mu), json_float(lam, sizeof lam, c->lam),
           json_float(kp, sizeof kp, KP), json_float(kd, sizeof kd, KD));
  publish_json(&c->info_pub, text);
}

static void publish_run_stats(Controller * c)
{
  char text[256], compute_s[32];
  /* on simulated time the node's clock reads the last state's stamp */
  snprintf(text, sizeof text, "{\"role\": \"controller\", \"node\": \"/" NAME "\", "
           "\"steps\": %ld, \"compute_s\": %s, \"clock_ns\": %ld}", (long)c->steps,
           json_float(compute_s, sizeof compute_s, c->compute_s),
           (long)(c->answered_ns < 0 ? 0 : c->answered_ns));
  publish_json(&c->stats_pub, text);
}

static void start(Controller * c, int argc, char ** argv)
{
  rcl_allocator_t allocator = rcl_get_default_allocator();
  rcl_init_options_t init_options = rcl_get_zero_initialized_init_options();
  CHECK(rcl_init_options_init(&init_options, allocator));
  c->context = rcl_get_zero_initialized_context();
  CHECK(rcl_init(argc, (const char * const *)argv, &init_options, &c->context));
  c->node = rcl_get_zero_initialized_node();
  rcl_node_options_t node_options = rcl_node_get_default_options();
  CHECK(rcl_node_init(&c->node, NAME, "", &c->context, &node_options));
  c->mu = parameter(&c->context, "mu", 1.0);
  c->lam = parameter(&c->context, "lam", 5.0);
  rcl_node_t * n = &c->node;
  c->desired_pub = publisher(n, MSG(trajectory_msgs, JointTrajectory), "/vdp/desired", STEP);
  c->command_pub = publisher(n, MSG(geometry_msgs, WrenchStamped), "/vdp/command", STEP);
  c->info_pub = publisher(n, MSG(std_msgs, String), "/vdp/run_info", LATCHED);
  c->stats_pub = publisher(n, MSG(std_msgs, String), "/vdp/run_stats", LATCHED);
  c->state_sub = subscription(n, MSG(sensor_msgs, JointState), "/vdp/state", STEP);
  c->status_sub = subscription(n, MSG(std_msgs, String), "/vdp/run_status", LATCHED);
  c->wait_set = rcl_get_zero_initialized_wait_set();
  CHECK(rcl_wait_set_init(&c->wait_set, 2, 0, 0, 0, 0, 0, &c->context, allocator));

  c->desired = trajectory_msgs__msg__JointTrajectory__create();
  rosidl_runtime_c__String__Sequence__init(&c->desired->joint_names, 1);
  rosidl_runtime_c__String__assign(&c->desired->joint_names.data[0], "x");
  trajectory_msgs__msg__JointTrajectoryPoint__Sequence__init(&c->desired->points, 1);
  trajectory_msgs__msg__JointTrajectoryPoint * point = &c->desired->points.data[0];
  rosidl_runtime_c__double__Sequence__init(&point->positions, 1);
  rosidl_runtime_c__double__Sequence__init(&point->velocities, 1);
  rosidl_runtime_c__double__Sequence__init(&point->accelerations, 1);
  c->command = geometry_msgs__msg__WrenchStamped__create();
  c->answered_ns = -1;
  publish_run_info(c);
}

/* F = F_FF + F_FB at the state, with the operations in the order of the Python law. */
static void answer(Controller * c, const sensor_msgs__msg__JointState * state)
{
  int64_t ns = (int64_t)state->header.stamp.sec * 1000000000 + state->header.stamp.nanosec;
  if (ns != c->answered_ns) {
    double started = monotonic_s();
    double t = (double)ns / 1e9, x = state->position.data[0], v = state->velocity.data[0];
    double s = sin(t), co = cos(t);
    double xd = c->lam * s, vd = c->lam * co, ad = -c->lam * s;
    double feedforward = ad - c->mu * (1.0 - xd * xd) * vd + xd;
    double force = feedforward + (-KD * (vd - v) - KP * (xd - x));
    c->compute_s += monotonic_s() - started;
    c->steps++;
    trajectory_msgs__msg__JointTrajectoryPoint * point = &c->desired->points.data[0];
    point->positions.data[0] = xd;
    point->velocities.data[0] = vd;
    point->accelerations.data[0] = ad;
    c->desired->header.stamp = state->header.stamp;  /* copied exactly */
    c->command->header.stamp = state->header.stamp;
    c->command->wrench.force.x = force;
    c->answered_ns = ns;
  }
  CHECK(rcl_publish(&c->desired_pub, c->desired, NULL));
  CHECK(rcl_publish(&c->command_pub, c->command, NULL));  /* last */
}

/* A run status JSON, e.g. {"state": "finished", ...}: 1 if the run has ended. */
static int run_ended(const char * json)
{
  const char * key = strstr(json, "\"state\"");
  return key && (strstr(key, "\"finished\"") || strstr(key, "\"failed\"") ||
                 strstr(key, "\"diverged\""));
}

/* Waits up to 100 ms and answers what came: the exit code once the node is to end, or -1. */
static int spin_once(Controller * c, sensor_msgs__msg__JointState * state,
                     std_msgs__msg__String * status)
{
  CHECK(rcl_wait_set_clear(&c->wait_set));
  CHECK(rcl_wait_set_add_subscription(&c->wait_set, &c->state_sub, NULL));
  CHECK(rcl_wait_set_add_subscription(&c->wait_set, &c->status_sub, NULL));
  rcl_ret_t waited = rcl_wait(&c->wait_set, RCL_MS_TO_NS(100));
  if (waited != RCL_RET_TIMEOUT) {
    CHECK(waited);
  }
  while (rcl_take(&c->state_sub, state, NULL, NULL) == RCL_RET_OK) {
    c->last_state_s = monotonic_s();
    const char * to = state->header.frame_id.data;
    if (to[0] == '\0' || strcmp(to, NAME) == 0) {  /* else another controller answers */
      answer(c, state);
    }
  }
  while (rcl_take(&c->status_sub, status, NULL, NULL) == RCL_RET_OK) {
    if (run_ended(status->data.data)) {
      publish_run_stats(c);
      return 0;
    }
  }
  if (c->last_state_s > 0.0 && monotonic_s() - c->last_state_s > PLANT_TIMEOUT_S) {
    return 1;  /* the plant fell silent */
  }
  return interrupted ? 130 : -1;
}

/* Waits (2 s at most each) until the last messages are acknowledged, then shuts down. */
static void finish(Controller * c)
{
  const rcl_publisher_t * last[] = {&c->desired_pub, &c->command_pub, &c->stats_pub};
  for (int i = 0; i < 3; i++) {
    rcl_ret_t acked = rcl_publisher_wait_for_all_acked(last[i], RCL_S_TO_NS(2));
    if (acked != RCL_RET_OK && acked != RCL_RET_TIMEOUT) {
      RELEASE(acked);
    }
  }
  trajectory_msgs__msg__JointTrajectory__destroy(c->desired);
  geometry_msgs__msg__WrenchStamped__destroy(c->command);
  RELEASE(rcl_node_fini(&c->node));
  RELEASE(rcl_shutdown(&c->context));
}

int main(int argc, char ** argv)
{
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  Controller c = {0};
  start(&c, argc, argv);
  sensor_msgs__msg__JointState * state = sensor_msgs__msg__JointState__create();
  std_msgs__msg__String * status = std_msgs__msg__String__create();
  int code;
  while ((code = spin_once(&c, state, status)) < 0) {}
  sensor_msgs__msg__JointState__destroy(state);
  std_msgs__msg__String__destroy(status);
  finish(&c);
  return code;
}
