/* What the native plant and the bench's ping-pong share of a node on rcl: starting one,
 * its publishers and subscriptions with the loop's QoS (vdp_plant/protocol.py), the steady
 * clock, numpy's percentiles, and JSON as Python's json module writes it.
 * native_controller.c does not use it: it is docs/protocol.md's example, whole in one file
 * for a user to copy. */
#ifndef VDP_NATIVE_RCL_NODE_H
#define VDP_NATIVE_RCL_NODE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

#include <rcl/error_handling.h>
#include <rcl/rcl.h>

#define MSG(package, type) ROSIDL_GET_MSG_TYPE_SUPPORT(package, msg, type)
/* A failed rcl call ends the program with why (exit 1). */
#define CHECK(call) do { if ((call) != RCL_RET_OK) { \
  fprintf(stderr, "%s: %s failed: %s\n", program_name, #call, rcl_get_error_string().str); \
  exit(1); } } while (0)
/* At the end: a failure is reported, and the rest is still done. */
#define RELEASE(call) do { if ((call) != RCL_RET_OK) { \
  fprintf(stderr, "%s: %s failed: %s\n", program_name, #call, rcl_get_error_string().str); \
  rcl_reset_error(); } } while (0)

extern const char * program_name;  /* each program defines it: its messages start with it */

/* Reliable, keep all, volatile: a slow reader slows the writer down, never loses a sample. */
extern const rmw_qos_profile_t STEP_QOS;
/* Reliable, keep last 16, transient local: run info and status, for late joiners. */
extern const rmw_qos_profile_t LATCHED_QOS;
/* Best effort, keep last 1: heartbeats, where the latest one alone matters. */
extern const rmw_qos_profile_t PROGRESS_QOS;

/* rcl initialised from the command line (--ros-args included): its arguments are then
 * known, and no DDS participant exists yet (the first node makes it). */
void context_start(rcl_context_t * context, int argc, char ** argv);
/* A node `name` on `context`. */
void node_start(rcl_context_t * context, rcl_node_t * node, const char * name);
rcl_publisher_t publisher(rcl_node_t * node, const rosidl_message_type_support_t * type,
                          const char * topic, rmw_qos_profile_t qos);
rcl_subscription_t subscription(rcl_node_t * node, const rosidl_message_type_support_t * type,
                                const char * topic, rmw_qos_profile_t qos);

double monotonic_s(void);  /* the steady clock, as Python's time.monotonic() reads it */

void sort_values(double * values, size_t n);  /* ascending */
/* numpy.percentile's default (linear) of `sorted`, q in [0, 100]: its index and its
 * interpolation, bit for bit; NaN of none. */
double percentile(const double * sorted, size_t n, double q);

/* Text grown by appending, as the JSON of a run info or a reason is written. */
typedef struct {
  char * data;
  size_t length, capacity;
} Text;

void text_append(Text * text, const char * format, ...)
  __attribute__((format(printf, 2, 3)));
/* `value` as Python's repr writes a float: the shortest digits that read back the same,
 * with a decimal point (1.0, not 1), 'nan' and 'inf' as they are. */
const char * float_repr(char * out, size_t size, double value);
/* `value` as Python's json writes a float (NaN, Infinity where repr says nan, inf). */
void json_float(Text * text, double value);
void json_string(Text * text, const char * value);  /* quoted and escaped */
/* Publishes `json` as a std_msgs/String. */
rcl_ret_t publish_text(const rcl_publisher_t * pub, const char * json);

#endif
