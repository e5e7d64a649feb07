#include "rcl_node.h"

#include <math.h>
#include <stdarg.h>
#include <string.h>
#include <time.h>

#include <rosidl_runtime_c/string_functions.h>
#include <std_msgs/msg/string.h>

const rmw_qos_profile_t STEP_QOS = {
  RMW_QOS_POLICY_HISTORY_KEEP_ALL, 0, RMW_QOS_POLICY_RELIABILITY_RELIABLE,
  RMW_QOS_POLICY_DURABILITY_VOLATILE, RMW_QOS_DEADLINE_DEFAULT, RMW_QOS_LIFESPAN_DEFAULT,
  RMW_QOS_POLICY_LIVELINESS_SYSTEM_DEFAULT, RMW_QOS_LIVELINESS_LEASE_DURATION_DEFAULT, false};
const rmw_qos_profile_t LATCHED_QOS = {
  RMW_QOS_POLICY_HISTORY_KEEP_LAST, 16, RMW_QOS_POLICY_RELIABILITY_RELIABLE,
  RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL, RMW_QOS_DEADLINE_DEFAULT,
  RMW_QOS_LIFESPAN_DEFAULT, RMW_QOS_POLICY_LIVELINESS_SYSTEM_DEFAULT,
  RMW_QOS_LIVELINESS_LEASE_DURATION_DEFAULT, false};
const rmw_qos_profile_t PROGRESS_QOS = {
  RMW_QOS_POLICY_HISTORY_KEEP_LAST, 1, RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT,
  RMW_QOS_POLICY_DURABILITY_VOLATILE, RMW_QOS_DEADLINE_DEFAULT, RMW_QOS_LIFESPAN_DEFAULT,
  RMW_QOS_POLICY_LIVELINESS_SYSTEM_DEFAULT, RMW_QOS_LIVELINESS_LEASE_DURATION_DEFAULT, false};

void context_start(rcl_context_t * context, int argc, char ** argv)
{
  rcl_init_options_t init_options = rcl_get_zero_initialized_init_options();
  CHECK(rcl_init_options_init(&init_options, rcl_get_default_allocator()));
  *context = rcl_get_zero_initialized_context();
  CHECK(rcl_init(argc, (const char * const *)argv, &init_options, context));
  RELEASE(rcl_init_options_fini(&init_options));
}

void node_start(rcl_context_t * context, rcl_node_t * node, const char * name)
{
  *node = rcl_get_zero_initialized_node();
  rcl_node_options_t node_options = rcl_node_get_default_options();
  CHECK(rcl_node_init(node, name, "", context, &node_options));
}

rcl_publisher_t publisher(rcl_node_t * node, const rosidl_message_type_support_t * type,
                          const char * topic, rmw_qos_profile_t qos)
{
  rcl_publisher_t pub = rcl_get_zero_initialized_publisher();
  rcl_publisher_options_t options = rcl_publisher_get_default_options();
  options.qos = qos;
  CHECK(rcl_publisher_init(&pub, node, type, topic, &options));
  return pub;
}

rcl_subscription_t subscription(rcl_node_t * node, const rosidl_message_type_support_t * type,
                                const char * topic, rmw_qos_profile_t qos)
{
  rcl_subscription_t sub = rcl_get_zero_initialized_subscription();
  rcl_subscription_options_t options = rcl_subscription_get_default_options();
  options.qos = qos;
  CHECK(rcl_subscription_init(&sub, node, type, topic, &options));
  return sub;
}

double monotonic_s(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static int by_value(const void * a, const void * b)
{
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

void sort_values(double * values, size_t n)
{
  qsort(values, n, sizeof(double), by_value);
}

double percentile(const double * sorted, size_t n, double q)
{
  if (!n) {
    return NAN;
  }
  double index = (double)(n - 1) * (q / 100.0);
  double below = floor(index), t = index - below;
  size_t i = (size_t)below, j = i + 1 < n ? i + 1 : n - 1;
  double a = sorted[i], b = sorted[j], difference = b - a;
  return t >= 0.5 ? b - difference * (1.0 - t) : a + difference * t;
}

void text_append(Text * text, const char * format, ...)
{
  for (;;) {
    va_list args;
    va_start(args, format);
    size_t room = text->capacity - text->length;
    int wrote = vsnprintf(text->data ? text->data + text->length : NULL, room, format, args);
    va_end(args);
    if (wrote < 0) {
      fprintf(stderr, "%s: cannot format text\n", program_name);
      exit(1);
    }
    if ((size_t)wrote < room) {
      text->length += (size_t)wrote;
      return;
    }
    text->capacity = 2 * text->capacity + (size_t)wrote + 64;
    text->data = realloc(text->data, text->capacity);
    if (!text->data) {
      fprintf(stderr, "%s: out of memory\n", program_name);
      exit(1);
    }
  }
}

const char * float_repr(char * out, size_t size, double value)
{
  if (!isfinite(value)) {
    snprintf(out, size, "%s", isnan(value) ? "nan" : value > 0 ? "inf" : "-inf");
    return out;
  }
  char shortest[40];
  for (int precision = 0; precision <= 16; precision++) {  /* the fewest digits that read back */
    snprintf(shortest, sizeof shortest, "%.*e", precision, value);
    if (strtod(shortest, NULL) == value) {
      break;
    }
  }
  char digits[24];
  size_t n = 0;
  for (const char * c = shortest; *c != 'e'; c++) {
    if (*c >= '0' && *c <= '9') {
      digits[n++] = *c;
    }
  }
  digits[n] = '\0';
  int exponent = atoi(strchr(shortest, 'e') + 1);
  Text text = {0};
  text_append(&text, "%s", signbit(value) ? "-" : "");
  if (exponent < -4 || exponent >= 16) {  /* as repr: 1e+16, 1.5e-05 */
    text_append(&text, "%c%s%s", digits[0], n > 1 ? "." : "", digits + 1);
    text_append(&text, "e%c%02d", exponent < 0 ? '-' : '+', abs(exponent));
  } else if (exponent < 0) {  /* 0.00015 */
    text_append(&text, "0.");
    for (int i = -1; i > exponent; i--) {
      text_append(&text, "0");
    }
    text_append(&text, "%s", digits);
  } else {  /* 1500.0, 1.5 */
    for (int i = 0; i <= exponent; i++) {
      text_append(&text, "%c", (size_t)i < n ? digits[i] : '0');
    }
    text_append(&text, ".%s", (size_t)exponent + 1 < n ? digits + exponent + 1 : "0");
  }
  snprintf(out, size, "%s", text.data);
  free(text.data);
  return out;
}

void json_float(Text * text, double value)
{
  char digits[32];
  if (isnan(value)) {
    text_append(text, "NaN");
  } else if (isinf(value)) {
    text_append(text, value > 0 ? "Infinity" : "-Infinity");
  } else {
    text_append(text, "%s", float_repr(digits, sizeof digits, value));
  }
}

void json_string(Text * text, const char * value)
{
  text_append(text, "\"");
  for (const unsigned char * c = (const unsigned char *)value; *c; c++) {
    if (*c == '"' || *c == '\\') {
      text_append(text, "\\%c", *c);
    } else if (*c == '\n') {
      text_append(text, "\\n");
    } else if (*c < 0x20) {
      text_append(text, "\\u%04x", *c);
    } else {
      text_append(text, "%c", *c);
    }
  }
  text_append(text, "\"");
}

rcl_ret_t publish_text(const rcl_publisher_t * pub, const char * json)
{
  std_msgs__msg__String message;
  std_msgs__msg__String__init(&message);
  rosidl_runtime_c__String__assign(&message.data, json);
  rcl_ret_t ret = rcl_publish(pub, &message, NULL);
  std_msgs__msg__String__fini(&message);
  return ret;
}
