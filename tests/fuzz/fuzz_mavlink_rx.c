/* fuzz_mavlink_rx.c - libFuzzer harness for the MAVLink receiver
 * (platform/mavlink_out.c: sfm_mavlink_rx_init, sfm_mavlink_parse) and a
 * round trip through the project's encoders.
 *
 * 1. The raw input is fed to sfm_mavlink_parse on channel FUZZ_CHAN, once in
 *    one call and once split into chunks (sizes from the input's first
 *    byte); both runs must report the same messages and counters (the
 *    parser is byte-wise: chunking must not matter).
 * 2. The input bytes also become ODOMETRY / VISION_POSITION_ESTIMATE /
 *    HEARTBEAT / NAMED_VALUE_FLOAT arguments (raw doubles: NaN, Inf,
 *    anything); each encoded frame must parse back as exactly one message
 *    with its id, sysid and compid and no error (channel FUZZ_CHAN_RT).
 *
 * The channel's parse state lives inside mavlink_out.c (the generated
 * helpers are static inline there) and sfm_mavlink_rx_init does not reset
 * it, so each run first flushes the channel with FUZZ_FLUSH zero bytes
 * (longer than any frame: whatever partial frame was left completes or
 * fails, and zeros are not a start byte), then calls sfm_mavlink_rx_init.
 */
#define _GNU_SOURCE
#include "fuzz_common.h"

#include "sfm_mavlink.h"

#define FUZZ_CHAN 1
#define FUZZ_CHAN_RT 2
#define FUZZ_FLUSH 300
#define FUZZ_MAX_MSGS 4096
/* The shortest complete frame: MAVLink 1, empty payload (STX len seq sys comp id crc crc). */
#define FUZZ_MIN_FRAME 8

typedef struct {
    uint32_t msgid;
    uint8_t sysid, compid;
} msg_rec_t;

typedef struct {
    const sfm_mavlink_rx_t *rx;
    uint32_t fc_before;       /* n_fc_heartbeats before this message */
    uint32_t msgs_before;
    int n;
    msg_rec_t rec[FUZZ_MAX_MSGS];
    int overflow;
} rx_log_t;

/* Called by the parser after it has updated rx for the message. */
static void on_msg(uint32_t msgid, uint8_t sysid, uint8_t compid, void *user)
{
    rx_log_t *L = user;
    const sfm_mavlink_rx_t *rx = L->rx;
    uint32_t dfc = rx->n_fc_heartbeats - L->fc_before;

    FUZZ_CHECK(msgid < (1u << 24), "msgid %lu over 24 bits", (unsigned long)msgid);
    FUZZ_CHECK(rx->last_msgid == msgid, "last_msgid %lu, callback for %lu", (unsigned long)rx->last_msgid,
               (unsigned long)msgid);
    FUZZ_CHECK(rx->n_msgs == L->msgs_before + 1, "n_msgs %lu after %lu: one message per callback",
               (unsigned long)rx->n_msgs, (unsigned long)L->msgs_before);
    FUZZ_CHECK(dfc <= 1, "n_fc_heartbeats grew by %lu for one message", (unsigned long)dfc);
    FUZZ_CHECK(dfc == 0 || msgid == SFM_MAVLINK_MSG_HEARTBEAT, "FC heartbeat counted for msgid %lu",
               (unsigned long)msgid);
    if (msgid == SFM_MAVLINK_MSG_HEARTBEAT && compid == 1 /* MAV_COMP_ID_AUTOPILOT1 */)
        FUZZ_CHECK(dfc == 1, "HEARTBEAT from compid 1 not counted as a flight controller's");
    if (dfc == 1)
        FUZZ_CHECK(rx->fc_sysid == sysid && rx->fc_compid == compid, "fc ids %u/%u, message from %u/%u",
                   rx->fc_sysid, rx->fc_compid, sysid, compid);
    L->fc_before = rx->n_fc_heartbeats;
    L->msgs_before = rx->n_msgs;
    if (L->n < FUZZ_MAX_MSGS) {
        L->rec[L->n].msgid = msgid;
        L->rec[L->n].sysid = sysid;
        L->rec[L->n].compid = compid;
        L->n++;
    } else {
        L->overflow = 1;
    }
}

static void flush_channel(uint8_t chan)
{
    static const uint8_t zeros[FUZZ_FLUSH];
    sfm_mavlink_rx_t junk;
    sfm_mavlink_rx_init(&junk, chan);
    (void)sfm_mavlink_parse(&junk, zeros, sizeof zeros, NULL, NULL);
}

/* check_accepted: counters after sfm_mavlink_parse of `fed` bytes from a
 * clean channel (include/sfm_mavlink.h):
 *  - the returns summed = n_msgs = callbacks;
 *  - n_msgs <= fed / FUZZ_MIN_FRAME (every message consumes its own bytes),
 *    n_errors <= fed, n_fc_heartbeats <= n_msgs;
 *  - the FC fields are those of a counted HEARTBEAT (checked per message
 *    in on_msg, with last_msgid and the id range). */
static void check_accepted(const sfm_mavlink_rx_t *rx, long returned, const rx_log_t *L, size_t fed)
{
    FUZZ_CHECK(returned >= 0 && (unsigned long)returned == rx->n_msgs, "returned %ld, n_msgs %lu", returned,
               (unsigned long)rx->n_msgs);
    FUZZ_CHECK(L->overflow || (unsigned long)L->n == rx->n_msgs, "callbacks %d, n_msgs %lu", L->n,
               (unsigned long)rx->n_msgs);
    FUZZ_CHECK((size_t)rx->n_msgs * FUZZ_MIN_FRAME <= fed, "%lu messages from %zu bytes", (unsigned long)rx->n_msgs,
               fed);
    FUZZ_CHECK(rx->n_errors <= fed, "%lu errors from %zu bytes", (unsigned long)rx->n_errors, fed);
    FUZZ_CHECK(rx->n_fc_heartbeats <= rx->n_msgs, "fc heartbeats %lu > messages %lu",
               (unsigned long)rx->n_fc_heartbeats, (unsigned long)rx->n_msgs);
    if (rx->n_msgs == 0) FUZZ_CHECK(rx->last_msgid == 0, "last_msgid %lu without messages", (unsigned long)rx->last_msgid);
}

static long run_parse(sfm_mavlink_rx_t *rx, rx_log_t *L, const uint8_t *data, size_t size, size_t chunk)
{
    long total = 0;
    flush_channel(FUZZ_CHAN);
    sfm_mavlink_rx_init(rx, FUZZ_CHAN);
    FUZZ_CHECK(rx->chan == FUZZ_CHAN && rx->n_msgs == 0 && rx->n_errors == 0 && rx->n_fc_heartbeats == 0,
               "rx_init left state");
    memset(L, 0, sizeof *L);
    L->rx = rx;
    for (size_t off = 0; off < size;) {
        size_t k = size - off < chunk ? size - off : chunk;
        int got = sfm_mavlink_parse(rx, data + off, k, on_msg, L);
        /* a message completes on one byte: at most one per byte fed */
        FUZZ_CHECK(got >= 0 && (size_t)got <= k, "parse of %zu bytes returned %d", k, got);
        total += got;
        off += k;
    }
    return total;
}

/* One encoded frame must come back as exactly one message. */
static void roundtrip(const uint8_t *buf, size_t n, uint32_t msgid, uint8_t sysid, uint8_t compid, const char *what)
{
    static rx_log_t L;
    sfm_mavlink_rx_t rx;
    FUZZ_CHECK(n > 0 && n <= SFM_MAVLINK_MAX_FRAME, "%s: encoded length %zu", what, n);
    FUZZ_CHECK(buf[0] == 0xFD, "%s: magic 0x%02x, not MAVLink 2", what, buf[0]);
    flush_channel(FUZZ_CHAN_RT);
    sfm_mavlink_rx_init(&rx, FUZZ_CHAN_RT);
    memset(&L, 0, sizeof L);
    L.rx = &rx;
    int got = sfm_mavlink_parse(&rx, buf, n, on_msg, &L);
    FUZZ_CHECK(got == 1 && rx.n_errors == 0, "%s: parsed %d messages, %lu errors from its own %zu-byte frame", what,
               got, (unsigned long)rx.n_errors, n);
    FUZZ_CHECK(L.rec[0].msgid == msgid && L.rec[0].sysid == sysid && L.rec[0].compid == compid,
               "%s: came back as msgid %lu sys %u comp %u", what, (unsigned long)L.rec[0].msgid, L.rec[0].sysid,
               L.rec[0].compid);
}

static void encoders(const uint8_t *data, size_t size)
{
    fuzz_bytes_t b = { data, size, 0 };
    uint8_t buf[SFM_MAVLINK_MAX_FRAME + 16];
    double p[3], q[4], v[3], w[3], pc[21], vc[21];
    uint8_t seq = fuzz_u8(&b), sysid = fuzz_u8(&b), compid = fuzz_u8(&b), flags = fuzz_u8(&b);
    uint8_t want_comp = compid ? compid : (uint8_t)SFM_MAVLINK_COMP_VIO;
    uint64_t usec = 0;
    for (int i = 0; i < 8; i++) usec = usec << 8 | fuzz_u8(&b);
    for (int i = 0; i < 3; i++) p[i] = fuzz_f64(&b);
    for (int i = 0; i < 4; i++) q[i] = fuzz_f64(&b);
    for (int i = 0; i < 3; i++) v[i] = fuzz_f64(&b);
    for (int i = 0; i < 3; i++) w[i] = fuzz_f64(&b);
    for (int i = 0; i < 21; i++) pc[i] = fuzz_f64(&b);
    for (int i = 0; i < 21; i++) vc[i] = fuzz_f64(&b);
    uint8_t s0 = seq;
    size_t n = sfm_mavlink_odometry(buf, sizeof buf, sysid, compid, usec, p, q, flags & 1 ? v : NULL,
                                    flags & 2 ? w : NULL, flags & 4 ? pc : NULL, flags & 8 ? vc : NULL,
                                    fuzz_u8(&b), (int8_t)fuzz_u8(&b), &seq);
    roundtrip(buf, n, SFM_MAVLINK_MSG_ODOMETRY, sysid, want_comp, "odometry");
    FUZZ_CHECK(seq == (uint8_t)(s0 + 1), "odometry: seq %u after %u", seq, s0);
    n = sfm_mavlink_vision_position(buf, sizeof buf, sysid, compid, usec, p, q, flags & 4 ? pc : NULL, fuzz_u8(&b),
                                    &seq);
    roundtrip(buf, n, SFM_MAVLINK_MSG_VISION_POSITION_ESTIMATE, sysid, want_comp, "vision_position_estimate");
    n = sfm_mavlink_heartbeat(buf, sizeof buf, sysid, compid, fuzz_u8(&b), &seq);
    roundtrip(buf, n, SFM_MAVLINK_MSG_HEARTBEAT, sysid, want_comp, "heartbeat");
    {
        char name[16];
        for (int i = 0; i < 15; i++) name[i] = (char)fuzz_u8(&b);
        name[15] = '\0';
        float fv;
        double dv = fuzz_f64(&b);
        fv = (float)(isfinite(dv) && fabs(dv) < 3e38 ? dv : (isnan(dv) ? dv : 0.0));
        n = sfm_mavlink_named_float(buf, sizeof buf, sysid, compid, (uint32_t)usec, name, fv, &seq);
        roundtrip(buf, n, 251u, sysid, want_comp, "named_value_float");
    }
    /* too small a buffer: nothing written, seq unchanged */
    {
        uint8_t small[12], s1 = seq;
        memset(small, 0x5A, sizeof small);
        n = sfm_mavlink_odometry(small, sizeof small, sysid, compid, usec, p, q, NULL, NULL, NULL, NULL, 0, 0, &seq);
        FUZZ_CHECK(n == 0 && seq == s1, "odometry into 12 bytes: %zu, seq %u -> %u", n, s1, seq);
        for (size_t i = 0; i < sizeof small; i++) FUZZ_CHECK(small[i] == 0x5A, "wrote into a too-small buffer");
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static rx_log_t L1, L2;
    sfm_mavlink_rx_t rx1, rx2;

    long r1 = run_parse(&rx1, &L1, data, size, size ? size : 1);
    check_accepted(&rx1, r1, &L1, size);
    FUZZ_LOG("mavlink_rx: %ld msgs, %lu errors, %lu fc heartbeats", r1, (unsigned long)rx1.n_errors, (unsigned long)rx1.n_fc_heartbeats);

    size_t chunk = size ? 1 + data[0] % 64 : 1;
    long r2 = run_parse(&rx2, &L2, data, size, chunk);
    check_accepted(&rx2, r2, &L2, size);
    FUZZ_CHECK(r1 == r2 && rx1.n_msgs == rx2.n_msgs && rx1.n_errors == rx2.n_errors &&
                   rx1.n_fc_heartbeats == rx2.n_fc_heartbeats && rx1.last_msgid == rx2.last_msgid,
               "chunks of %zu change the result: msgs %lu/%lu errors %lu/%lu fc %lu/%lu", chunk,
               (unsigned long)rx1.n_msgs, (unsigned long)rx2.n_msgs, (unsigned long)rx1.n_errors,
               (unsigned long)rx2.n_errors, (unsigned long)rx1.n_fc_heartbeats, (unsigned long)rx2.n_fc_heartbeats);
    if (rx1.n_fc_heartbeats)
        FUZZ_CHECK(rx1.fc_sysid == rx2.fc_sysid && rx1.fc_compid == rx2.fc_compid &&
                       rx1.fc_autopilot == rx2.fc_autopilot && rx1.fc_type == rx2.fc_type &&
                       rx1.fc_system_status == rx2.fc_system_status,
                   "chunking changes the flight controller fields");
    for (int i = 0; i < L1.n && i < L2.n; i++)
        FUZZ_CHECK(L1.rec[i].msgid == L2.rec[i].msgid && L1.rec[i].sysid == L2.rec[i].sysid &&
                       L1.rec[i].compid == L2.rec[i].compid,
                   "chunking changes message %d", i);

    encoders(data, size);
    return 0;
}
