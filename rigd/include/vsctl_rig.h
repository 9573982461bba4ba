/* vsctl_rig.h — the rig side of vsctl-rig/2 (docs/rig-protocol.md), in C.
 *
 * Three parts, one header:
 *
 *  1. The daemon library.  A non-real-time thread (vsrig_server_start) serves the protocol:
 *     hello with a nonce, HMAC-SHA256 mutual authentication when a token is set (loopback only
 *     without one), configure / arm / start / stop / status / heartbeat / resume, the watchdog,
 *     trial-finished with next_seq.  The real-time side calls the vsrig_publish_* functions,
 *     which never block, never allocate and make no system call: each writes one record into
 *     a lock-free single-producer ring per stream, sized for the protocol's resume buffer.
 *     The rings are the resume buffer; the protocol thread reads them at the client's pace.
 *     A slow or dead client costs buffered samples (counted in `dropped`), never a tick.
 *
 *  2. A hardware abstraction (vsrig_hal: read encoders, write the DAC, get a camera frame) and
 *     a simulated HAL: the rigid two-link arm with LuGre friction, encoder and DAC
 *     quantisation, cogging and torque noise, and the 30 Hz camera with its latency — the
 *     model and parameters of vsctl's simulated rig (docs/controller.md).
 *
 *  3. A reference firmware: PD initialisation, Theorem 1 (sosm) and Theorem 2 (sosm-friction)
 *     as vsctl/control/sosm.py computes them from the configuration the client sends, and the
 *     rig's Euler + Butterworth velocity (docs/log-format.md, firmware contract).
 *
 * Real-time rules (docs/rig-side.md): every function marked RT may be called from a hard
 * real-time task; it takes no lock, allocates nothing, makes no system call and returns in
 * bounded time.  String arguments marked "static" must have static storage duration (string
 * literals): the ring keeps the pointer, not a copy.  Everything else is non-RT.
 *
 * Units: SI, pixels; pairs are [joint 1, joint 2] or [u, v]; t is rig time since trial start, s.
 */
#ifndef VSCTL_RIG_H
#define VSCTL_RIG_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define VSRIG_PROTOCOL "vsctl-rig"
#define VSRIG_VERSION 2
#define VSRIG_DEFAULT_PORT 7411
#define VSRIG_MAX_THETA 16  /* adapted parameters: θb (3 or 5), Θf (4), σ12 (2) */
#define VSRIG_EVENT_TEXT 128
#define VSRIG_EVENT_FIELDS 6

/* Streams of the protocol (docs/rig-protocol.md, Samples). */
enum vsrig_stream {
    VSRIG_ENCODER = 1, VSRIG_TORQUE = 2, VSRIG_CAMERA = 3, VSRIG_STATE = 4, VSRIG_EVENTS = 5,
    VSRIG_TRUTH = 6
};
#define VSRIG_NSTREAMS 6

/* Why a trial ended (trial-finished "reason"). */
enum vsrig_reason {
    VSRIG_RUNNING = 0, VSRIG_COMPLETE, VSRIG_STOPPED, VSRIG_WATCHDOG, VSRIG_JOINT_LIMIT,
    VSRIG_SHUTDOWN, VSRIG_ERROR
};
const char *vsrig_reason_name(int reason);

/* ---- records the real-time side publishes ------------------------------------------------ */

typedef struct {
    const char *mode;  /* static: "pd-init" or "visual-servo" */
    double xsd[2], xsd_dot[2], xs_hat[2], xs_dot_hat[2], s_sdelta[2], sq_hat[2], xr_dot[2];
    int n_theta;
    double theta_hat[VSRIG_MAX_THETA];
} vsrig_state;

enum vsrig_field_type { VSRIG_F_INT = 1, VSRIG_F_NUM, VSRIG_F_PAIR, VSRIG_F_STR, VSRIG_F_NULL };

typedef struct {
    const char *key;  /* static */
    int type;         /* enum vsrig_field_type */
    int64_t i;
    double d[2];
    const char *s;    /* static */
} vsrig_field;

typedef struct {
    double t;
    const char *level;  /* static: "info", "warning", "error" */
    const char *code;   /* static: "trial-start", "saturation", ... */
    char text[VSRIG_EVENT_TEXT];
    int n_fields;       /* 0: "data": null */
    vsrig_field data[VSRIG_EVENT_FIELDS];
} vsrig_event;

/* RT helpers to fill an event (bounded copies, no allocation). */
void vsrig_event_init(vsrig_event *e, double t, const char *level, const char *code,
                      const char *text);
void vsrig_event_int(vsrig_event *e, const char *key, int64_t v);
void vsrig_event_num(vsrig_event *e, const char *key, double v);
void vsrig_event_pair(vsrig_event *e, const char *key, double a, double b);
void vsrig_event_str(vsrig_event *e, const char *key, const char *static_value);

/* ---- the daemon ---------------------------------------------------------------------------- */

typedef struct vsrig_server vsrig_server;

/* What the firmware's configure callback returns about a trial it accepts.  The strings are
 * JSON texts allocated with malloc; the library takes them over (and frees them). */
typedef struct {
    long ticks;                 /* planned control ticks */
    double duration_s;
    double rate_hz[VSRIG_NSTREAMS + 1];  /* samples per second of each stream (ring sizing) */
    int publishes_state;
    char *experiment_params;    /* JSON object */
    char *rig_config;           /* JSON object: the configuration as the rig will run it */
    char *truth;                /* JSON object (simulated rigs), or NULL */
} vsrig_trial_info;

/* The firmware's non-RT side, called from the protocol thread.  Each returns 0 on success;
 * on failure it writes a message into err (and configure may name the error type in
 * err_type: "invalid-trial" unless set). */
typedef struct {
    int (*configure)(void *user, const char *trial_json, vsrig_trial_info *info,
                     char *err_type, char *err, size_t errlen);
    int (*arm)(void *user, char *err, size_t errlen);
    /* Begin the trial: from now on the RT side runs ticks and publishes.  It must end with
     * vsrig_rt_finish (after the last sample, or at once when vsrig_rt_end_requested). */
    int (*start)(void *user, char *err, size_t errlen);
    /* Optional: the trial is being ended by the daemon (watchdog, stop, shutdown): a second
     * line of defence besides the RT side's own zeroing (e.g. disable the drives). */
    void (*ending)(void *user, int reason);
    /* Optional: the daemon is shutting down; wait until the RT side has stopped. */
    void (*join)(void *user);
} vsrig_firmware_ops;

typedef void (*vsrig_log_fn)(void *user, const char *line);

typedef struct {
    const char *host;           /* default "127.0.0.1"; non-loopback needs a token */
    int port;                   /* 0: ephemeral (vsrig_server_port tells which) */
    const unsigned char *token; /* shared secret for HMAC-SHA256, or NULL */
    size_t token_len;
    double buffer_s;            /* resume buffer, s (default 10) */
    double idle_s;              /* idle connection timeout after the handshake (default 60) */
    int max_connections;        /* default 32 */
    const char *rig_id;         /* hello "rig_id" */
    int simulated;              /* hello "simulated" */
    const vsrig_firmware_ops *ops;
    void *user;                 /* passed to ops and log */
    vsrig_log_fn log;           /* daemon log lines (non-RT), or NULL */
} vsrig_server_opts;

/* Non-RT.  NULL with a message in err on failure (bad address, port in use, ...). */
vsrig_server *vsrig_server_new(const vsrig_server_opts *opts, char *err, size_t errlen);
int vsrig_server_port(const vsrig_server *s);
/* Serve in a new thread (non-RT).  0 on success. */
int vsrig_server_start(vsrig_server *s);
/* End any running trial ("shutdown", torque zeroed), close every connection, join the
 * thread, free everything. */
void vsrig_server_free(vsrig_server *s);

/* ---- the real-time side -------------------------------------------------------------------- */

/* RT.  Publish one sample; the stream's sequence number is assigned here.  Return 0, or -1
 * when no trial is running (the sample is not kept). */
int vsrig_publish_encoder(vsrig_server *s, uint32_t tick, double t, const int32_t counts[2],
                          const double q[2], const double qd[2]);
int vsrig_publish_torque(vsrig_server *s, uint32_t tick, double t, const double tau[2],
                         const double tau_demand[2], const int32_t dac[2]);
int vsrig_publish_camera(vsrig_server *s, uint32_t frame, double t_capture, uint32_t tick,
                         const double xs[2], int valid);
int vsrig_publish_state(vsrig_server *s, uint32_t tick, double t, const vsrig_state *st);
int vsrig_publish_event(vsrig_server *s, const vsrig_event *e);
/* Simulated rigs only: the true plant state at the encoder instant. */
int vsrig_publish_truth(vsrig_server *s, uint32_t tick, double t, const double q[2],
                        const double qd[2], const double z[2], const double xs[2]);

/* RT.  The reason the daemon asks the trial to end (watchdog, stopped, shutdown), or 0.
 * The RT side checks it every tick and, when set, writes zero torque at once and calls
 * vsrig_rt_finish. */
int vsrig_rt_end_requested(const vsrig_server *s);
/* RT.  The trial has ended: publishes the watchdog/stopped event and the trial-end event
 * (unless reason is VSRIG_COMPLETE or VSRIG_JOINT_LIMIT, whose events the firmware published
 * itself), records the reason and marks the trial finished.  t is the rig time of the end.
 * After it no publish of this trial is kept. */
void vsrig_rt_finish(vsrig_server *s, int reason, double t);

/* RT.  Monotonic clock (CLOCK_MONOTONIC via the vDSO), s: not a system call on Linux x86-64;
 * provided for benchmarks and pacing. */
double vsrig_now_s(void);

/* ---- hardware abstraction ------------------------------------------------------------------ */

typedef struct {
    uint32_t frame;
    double t_capture;   /* s, trial time */
    uint32_t tick;      /* tick at which it reached the torque loop */
    double xs[2];       /* px; (-1, -1) when invalid */
    int valid;
} vsrig_frame;

typedef struct vsrig_hal vsrig_hal;
struct vsrig_hal {
    void *impl;
    /* RT.  Encoder counts (×4 quadrature) of both joints at the current tick. */
    void (*read_encoders)(vsrig_hal *h, int32_t counts[2]);
    /* RT.  Write the DAC codes; they hold until the next write (zero-order hold).  On the
     * simulated HAL this is where the plant advances one control tick. */
    void (*write_dac)(vsrig_hal *h, const int32_t codes[2]);
    /* RT.  A camera frame that reached the torque loop by tick `tick`: 1 and *out filled, or 0
     * when none is waiting.  Call until 0. */
    int (*get_frame)(vsrig_hal *h, uint32_t tick, vsrig_frame *out);
    /* RT, simulated HALs only (NULL otherwise): the true state for /sim/truth. */
    void (*truth)(vsrig_hal *h, double q[2], double qd[2], double z[2], double xs[2]);
    /* RT, simulated HALs only: frames captured but not yet delivered when the trial ends. */
    int (*leftover_frame)(vsrig_hal *h, vsrig_frame *out);
};

/* ---- the reference firmware and the simulated HAL ----------------------------------------- */

typedef struct vsrig_config vsrig_config;  /* the parts of a vsctl configuration the rig uses */

/* Non-RT.  Parse and validate a vsctl configuration table (JSON text, as `configure` carries
 * it); NULL with a message in err on failure.  Free with vsrig_config_free. */
vsrig_config *vsrig_config_parse(const char *rig_config_json, char *err, size_t errlen);
/* Non-RT.  The same from a whole trial definition (the JSON text the configure callback gets):
 * its "rig_config" table.  Use it rather than printing the table yourself: cJSON's printer can
 * drop the last bit of a number, this keeps every one (the echo is what the rig runs). */
vsrig_config *vsrig_config_from_trial(const char *trial_json, char *err, size_t errlen);
void vsrig_config_free(vsrig_config *c);

/* Non-RT.  The simulated HAL of a configuration (allocates; free with vsrig_sim_hal_free). */
vsrig_hal *vsrig_sim_hal_new(const vsrig_config *c);
void vsrig_sim_hal_free(vsrig_hal *h);

typedef struct vsrig_firmware vsrig_firmware;

/* Non-RT.  A trial of `experiment` on this configuration: validates the experiment plan and
 * builds the controller.  NULL with a message on failure. */
vsrig_firmware *vsrig_firmware_new(const vsrig_config *c, const char *experiment,
                                   double duration_s, char *err, size_t errlen);
void vsrig_firmware_free(vsrig_firmware *fw);
long vsrig_firmware_ticks(const vsrig_firmware *fw);
double vsrig_firmware_duration(const vsrig_firmware *fw);
int vsrig_firmware_publishes_state(const vsrig_firmware *fw);
/* Non-RT: malloc'd JSON object of what the rig was asked to do (the log's experiment_params). */
char *vsrig_firmware_params_json(const vsrig_firmware *fw);

/* RT.  One control tick k: read the encoders, compute the rig's velocity, take the frames that
 * arrived, run the controller, saturate, write the DAC, publish every sample.  Returns
 * VSRIG_RUNNING, or the reason the trial ended at this tick (VSRIG_JOINT_LIMIT; or the
 * daemon's end request, with zero torque written). */
int vsrig_firmware_tick(vsrig_firmware *fw, vsrig_hal *hal, vsrig_server *s, long k);
/* RT.  After the last tick: publish the leftover frames and the end of the trial, zero the
 * DAC, and vsrig_rt_finish(reason). */
void vsrig_firmware_finish(vsrig_firmware *fw, vsrig_hal *hal, vsrig_server *s, int reason);

/* JSON of the true plant (the configure reply's "truth"), malloc'd. */
char *vsrig_truth_json(const vsrig_config *c);

#ifdef __cplusplus
}
#endif
#endif
