/* The orchestrator's lockstep tick over shared memory, compiled: a block of ticks per call.
 *
 * Per tick k of the block (the Python loop of cosim/core/lockstep.py, step for step):
 *
 *   1. fmi2GetReal of the plant outputs into row k (a non-finite value ends the block);
 *   2. the reference trajectory's values of tick k after them in the row;
 *   3. the sensor frame (uint64 tick | float64 sensors[n_sensors], cosim/core/frames.py)
 *      copied into the request slot, its length stored, then its seq published; a
 *      controller asleep on the slot is woken (futex);
 *   4. wait for the reply slot's seq: spin (long or short, the adaptive policy of
 *      cosim/core/transport/spin.py), then sleep on a futex in slices of 1 ms until
 *      the timeout;
 *   5. the command frame (uint64 tick | uint64 compute_ns | float64 answer[n_answer])
 *      checked (length, tick echo, not an error frame) and its values copied after the
 *      sensors into row k; anything else ends the block, for Python to decode;
 *   6. fmi2SetReal of the commands (the first n_commands of the answer), fmi2DoStep
 *      from tick * dt over dt.
 *
 * The slot layout and protocol are those of cosim/core/transport/shm_channel.py
 * (words seq, length, crc, sleeping; payload 64 bytes on), for unchecked blocks only
 * (x86-64: stores become visible in program order). Stores of seq are release stores,
 * loads acquire loads; a full fence between publishing seq and reading the peer's
 * sleeping word means no wake-up is lost on this side.
 *
 * Timings per tick (ns, CLOCK_MONOTONIC, Python's perf_counter_ns): the plant (decoding
 * the reply, setting the commands, the step), the round trip (publish to reply seen),
 * the controller's compute_ns from the frame, and the tick's end.
 */
#define _GNU_SOURCE
#include <linux/futex.h>
#include <math.h>
#include <stdint.h>
#include <string.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

typedef int (*GetReal)(void*, const unsigned int*, size_t, double*);
typedef int (*SetReal)(void*, const unsigned int*, size_t, const double*);
typedef int (*DoStep)(void*, double, double, int);

enum { SEQ = 0, LENGTH = 1, SLEEPING = 3, PAYLOAD_WORDS = 8 };
enum {
    TICKS_DONE = 0,       /* every tick of the block */
    OUTPUTS_FAILED = 1,   /* fmi2GetReal returned status `detail` */
    NOT_FINITE = 2,       /* an output is NaN or infinite */
    NO_REPLY = 3,         /* no reply within the timeout */
    NOT_A_COMMAND = 4,    /* the reply is no command frame of this tick (Python decodes it) */
    COMMANDS_FAILED = 5,  /* fmi2SetReal returned status `detail` */
    STEP_FAILED = 6       /* fmi2DoStep returned status `detail` */
};
static const uint64_t FAILED_FRAME = UINT64_MAX;   /* compute_ns of an error frame */
static const int64_t SPIN_LONG_NS = 1000000, SPIN_SHORT_NS = 5000, SLEEP_SLICE_NS = 1000000;
static const int LONG_FAILURES = 3, PROBE_EVERY = 64;

typedef struct {
    void* component;
    GetReal get_real;
    SetReal set_real;
    DoStep do_step;
    const unsigned int* output_vr;
    const unsigned int* command_vr;
    volatile uint64_t* request;   /* the request slot's words, payload at request + 8 */
    volatile uint64_t* reply;
    uint64_t n_outputs, n_references, n_commands, n_answer, n_columns;
    uint64_t seq;                 /* the last request published */
    double dt, timeout_s;
    /* the spin policy (spin.py's SpinPolicy) */
    int64_t spin_long, waits, failures;
    /* what ended a block early: status, and the FMI status or the reply's length */
    int64_t status, detail;
} ShmTicks;

static inline void relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#else
    __asm__ __volatile__("" ::: "memory");
#endif
}

static int64_t now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static void futex_wait(volatile uint64_t* word, uint32_t expected, int64_t ns) {
    struct timespec span = {ns / 1000000000, ns % 1000000000};
    syscall(SYS_futex, (uint32_t*)word, FUTEX_WAIT, expected, &span, NULL, 0);
}

static void futex_wake(volatile uint64_t* word) {
    syscall(SYS_futex, (uint32_t*)word, FUTEX_WAKE, 1, NULL, NULL, 0);
}

static int published(volatile uint64_t* slot, uint64_t seq) {
    return __atomic_load_n(&slot[SEQ], __ATOMIC_ACQUIRE) == seq;
}

/* Spin for the reply `seq`, long or short as the policy says; 1 if it came. */
static int spin(ShmTicks* s, uint64_t seq) {
    s->waits++;
    int long_spin = s->spin_long || s->waits % PROBE_EVERY == 0;
    int64_t end = now_ns() + (long_spin ? SPIN_LONG_NS : SPIN_SHORT_NS);
    int caught = 0;
    for (;;) {
        for (int i = 0; i < 32; i++) {
            if (published(s->reply, seq)) { caught = 1; break; }
            relax();
        }
        if (caught || now_ns() >= end) break;
    }
    if (long_spin) {
        s->failures = caught ? 0 : s->failures + 1;
        s->spin_long = caught || s->failures < LONG_FAILURES;
    }
    return caught;
}

/* Sleep until the reply `seq` (1) or the deadline (0). */
static int sleep_until(ShmTicks* s, uint64_t seq, int64_t deadline) {
    volatile uint64_t* reply = s->reply;
    __atomic_store_n(&reply[SLEEPING], 1, __ATOMIC_SEQ_CST);
    int came = 0;
    for (;;) {
        uint64_t current = __atomic_load_n(&reply[SEQ], __ATOMIC_ACQUIRE);
        if (current == seq) { came = 1; break; }
        int64_t remaining = deadline - now_ns();
        if (remaining <= 0) break;
        futex_wait(reply, (uint32_t)current, remaining < SLEEP_SLICE_NS ? remaining : SLEEP_SLICE_NS);
    }
    __atomic_store_n(&reply[SLEEPING], 0, __ATOMIC_RELEASE);
    return came;
}

static void publish(ShmTicks* s, uint64_t tick, const double* sensors, uint64_t n_sensors) {
    volatile uint64_t* request = s->request;
    uint64_t* payload = (uint64_t*)(request + PAYLOAD_WORDS);
    payload[0] = tick;
    memcpy(payload + 1, sensors, n_sensors * sizeof(double));
    request[LENGTH] = 8 * (1 + n_sensors);
    __atomic_store_n(&request[SEQ], ++s->seq, __ATOMIC_RELEASE);
    __atomic_thread_fence(__ATOMIC_SEQ_CST);
    if (request[SLEEPING]) futex_wake(request);
}

static int all_finite(const double* values, uint64_t n) {
    double zero = 0.0;
    for (uint64_t i = 0; i < n; i++) zero += 0.0 * values[i];   /* 0 * inf, 0 * nan: nan */
    return zero == 0.0;
}

static long stop(ShmTicks* s, long done, int status, int64_t detail) {
    s->status = status;
    s->detail = detail;
    return done;
}

/* Ticks first .. first + n - 1; `references` (n x n_references) and `rows` (n x n_columns)
 * row-major, `timings` (n x 4: plant, round trip, compute, end). Returns the ticks done;
 * s->status says why the block ended (TICKS_DONE: all n). */
long cosim_shm_ticks(ShmTicks* s, long first, long n, const double* references, double* rows,
                     int64_t* timings) {
    const uint64_t n_sensors = s->n_outputs + s->n_references;
    const uint64_t answer_bytes = 8 * (2 + s->n_answer);
    const int64_t timeout_ns = (int64_t)(s->timeout_s * 1e9);
    for (long k = 0; k < n; k++) {
        const long tick = first + k;
        double* row = rows + k * s->n_columns;
        int status = s->get_real(s->component, s->output_vr, s->n_outputs, row);
        if (status != 0) return stop(s, k, OUTPUTS_FAILED, status);
        if (!all_finite(row, s->n_outputs)) return stop(s, k, NOT_FINITE, 0);
        memcpy(row + s->n_outputs, references + k * s->n_references,
               s->n_references * sizeof(double));
        const int64_t t0 = now_ns();
        publish(s, (uint64_t)tick, row, n_sensors);
        if (!published(s->reply, s->seq) && !spin(s, s->seq)
                && !sleep_until(s, s->seq, t0 + timeout_ns))
            return stop(s, k, NO_REPLY, 0);
        const int64_t t1 = now_ns();
        const uint64_t* answer = (const uint64_t*)(s->reply + PAYLOAD_WORDS);
        const uint64_t length = s->reply[LENGTH];
        if (length != answer_bytes || answer[0] != (uint64_t)tick || answer[1] == FAILED_FRAME)
            return stop(s, k, NOT_A_COMMAND, (int64_t)length);
        memcpy(row + n_sensors, answer + 2, s->n_answer * sizeof(double));
        status = s->set_real(s->component, s->command_vr, s->n_commands, row + n_sensors);
        if (status != 0) return stop(s, k, COMMANDS_FAILED, status);
        status = s->do_step(s->component, (double)tick * s->dt, s->dt, 1);
        if (status != 0) return stop(s, k, STEP_FAILED, status);
        const int64_t t2 = now_ns();
        int64_t* timing = timings + 4 * k;
        timing[0] = t2 - t1;
        timing[1] = t1 - t0;
        timing[2] = (int64_t)answer[1];
        timing[3] = t2;
    }
    return stop(s, n, TICKS_DONE, 0);
}
