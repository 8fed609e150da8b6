/* test_mavlink.c - MAVLink 2 output (issue 4): encoders parsed back with the
 * generated parser, the camera-to-FRD frame helper, transport specs, a UDP
 * round trip on 127.0.0.1 and the serial path over a pseudo-terminal. */
#define _XOPEN_SOURCE 700 /* posix_openpt & co. */
#define _DEFAULT_SOURCE 1 /* M_PI */
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "check.h"
#define SFM_MAVLINK_GENERATED
#include "sfm_mavlink.h"
#include "sfm_transport.h"

/* parse a byte buffer with the generated parser on channel 1 (channel 0 is
 * sfm_mavlink_parse's); returns the number of messages, the last in *out */
static int parse_all(const uint8_t *b, size_t n, mavlink_message_t *out, int *bad) {
    int got = 0;
    for (size_t i = 0; i < n; i++) {
        mavlink_message_t m;
        mavlink_status_t st;
        uint8_t r = mavlink_frame_char(MAVLINK_COMM_1, b[i], &m, &st);
        if (r == MAVLINK_FRAMING_OK) { *out = m; got++; }
        else if (r == MAVLINK_FRAMING_BAD_CRC && bad) (*bad)++;
    }
    return got;
}

static const double Rbc_fwd[9] = {0, 0, 1, 1, 0, 0, 0, 1, 0}; /* cam z->x, x->y, y->z */

static void test_encoders(void) {
    uint8_t buf[SFM_MAVLINK_MAX_FRAME];
    uint8_t seq = 7;
    double p[3] = {1.5, -2.25, 0.75}, q[4] = {0.9238795325112867, 0, 0, 0.3826834323650898};
    double v[3] = {0.1, 0.2, -0.3}, pc[21], vc[21];
    for (int i = 0; i < 21; i++) { pc[i] = 0.01 * (i + 1); vc[i] = 0.001 * (i + 1); }
    size_t n = sfm_mavlink_odometry(buf, sizeof buf, 42, 0, 123456789ull, p, q, v, NULL, pc, vc, 3, 87, &seq);
    CHECK(n > 12 && n <= SFM_MAVLINK_MAX_FRAME, "odometry length %zu", n);
    CHECK(buf[0] == 0xFD, "MAVLink 2 magic %02x", buf[0]);
    CHECK(seq == 8, "seq incremented to %u", seq);
    mavlink_message_t m;
    int bad = 0;
    CHECK(parse_all(buf, n, &m, &bad) == 1 && bad == 0, "odometry parsed, crc ok (bad %d)", bad);
    CHECK(m.msgid == MAVLINK_MSG_ID_ODOMETRY && m.sysid == 42 && m.compid == 197 && m.seq == 7,
          "odometry header msgid %u sys %u comp %u seq %u", m.msgid, m.sysid, m.compid, m.seq);
    CHECK(m.magic == MAVLINK_STX, "magic in message");
    mavlink_odometry_t o;
    mavlink_msg_odometry_decode(&m, &o);
    CHECK(o.time_usec == 123456789ull, "time_usec");
    CHECK(o.frame_id == MAV_FRAME_LOCAL_FRD && o.child_frame_id == MAV_FRAME_BODY_FRD,
          "frames %u %u", o.frame_id, o.child_frame_id);
    CHECK(o.estimator_type == MAV_ESTIMATOR_TYPE_VIO, "estimator %u", o.estimator_type);
    CHECK(o.x == (float)p[0] && o.y == (float)p[1] && o.z == (float)p[2], "position");
    CHECK(o.q[0] == (float)q[0] && o.q[3] == (float)q[3] && o.q[1] == 0.f, "quaternion");
    CHECK(o.vx == (float)v[0] && o.vy == (float)v[1] && o.vz == (float)v[2], "velocity");
    CHECK(isnan(o.rollspeed) && isnan(o.yawspeed), "angular rates unknown");
    int covok = 1;
    for (int i = 0; i < 21; i++)
        covok &= o.pose_covariance[i] == (float)pc[i] && o.velocity_covariance[i] == (float)vc[i];
    CHECK(covok, "covariances");
    CHECK(o.reset_counter == 3 && o.quality == 87, "reset %u quality %d", o.reset_counter, o.quality);

    /* unknown covariance and velocity */
    n = sfm_mavlink_odometry(buf, sizeof buf, 1, 5, 1, p, q, NULL, NULL, NULL, NULL, 0, -1, &seq);
    CHECK(parse_all(buf, n, &m, NULL) == 1, "odometry 2 parsed");
    mavlink_msg_odometry_decode(&m, &o);
    CHECK(isnan(o.pose_covariance[0]) && isnan(o.velocity_covariance[0]) && isnan(o.vx) &&
          o.quality == -1 && m.compid == 5, "unknowns as NaN, explicit compid");
    CHECK(sfm_mavlink_odometry(buf, 20, 1, 0, 1, p, q, v, NULL, pc, vc, 0, 0, &seq) == 0 && seq == 9,
          "too small buffer: 0, seq unchanged");

    n = sfm_mavlink_heartbeat(buf, sizeof buf, 42, 0, MAV_STATE_ACTIVE, &seq);
    CHECK(n == 21 && buf[0] == 0xFD, "heartbeat length %zu", n);
    CHECK(parse_all(buf, n, &m, NULL) == 1 && m.msgid == MAVLINK_MSG_ID_HEARTBEAT && m.seq == 9,
          "heartbeat parsed");
    mavlink_heartbeat_t hb;
    mavlink_msg_heartbeat_decode(&m, &hb);
    CHECK(hb.type == MAV_TYPE_ONBOARD_CONTROLLER && hb.autopilot == MAV_AUTOPILOT_INVALID &&
          hb.system_status == MAV_STATE_ACTIVE && hb.mavlink_version == 3 && m.compid == 197,
          "heartbeat fields type %u ap %u", hb.type, hb.autopilot);

    n = sfm_mavlink_vision_position(buf, sizeof buf, 42, 0, 99, p, q, pc, 2, &seq);
    CHECK(parse_all(buf, n, &m, NULL) == 1 && m.msgid == MAVLINK_MSG_ID_VISION_POSITION_ESTIMATE,
          "vision position parsed");
    mavlink_vision_position_estimate_t vp;
    mavlink_msg_vision_position_estimate_decode(&m, &vp);
    CHECK(vp.usec == 99 && vp.x == (float)p[0] && fabsf(vp.yaw - (float)(M_PI / 4)) < 1e-6f &&
          fabsf(vp.roll) < 1e-7f && fabsf(vp.pitch) < 1e-7f && vp.reset_counter == 2 &&
          vp.covariance[20] == (float)pc[20], "vision fields yaw %g", (double)vp.yaw);

    /* a corrupted byte is a CRC error */
    n = sfm_mavlink_heartbeat(buf, sizeof buf, 42, 0, MAV_STATE_ACTIVE, &seq);
    buf[12] ^= 0x55;
    bad = 0;
    CHECK(parse_all(buf, n, &m, &bad) == 0 && bad == 1, "corrupted: crc error %d", bad);
}

static void on_msg(uint32_t msgid, uint8_t sysid, uint8_t compid, void *user) {
    (void)sysid; (void)compid;
    if (msgid == MAVLINK_MSG_ID_HEARTBEAT) (*(int *)user)++;
}

static void test_parser_wrapper(void) {
    uint8_t buf[600];
    size_t n = 0;
    mavlink_message_t m;
    /* a flight controller's heartbeat (autopilot PX4, compid 1), ours, and garbage */
    mavlink_msg_heartbeat_pack(1, MAV_COMP_ID_AUTOPILOT1, &m, MAV_TYPE_QUADROTOR,
                               MAV_AUTOPILOT_PX4, 0, 0, MAV_STATE_STANDBY);
    n += mavlink_msg_to_send_buffer(buf + n, &m);
    buf[n++] = 0x00; buf[n++] = 0x13;
    n += sfm_mavlink_heartbeat(buf + n, sizeof buf - n, 42, 0, MAV_STATE_ACTIVE, NULL);
    size_t bad_at = n;
    n += sfm_mavlink_heartbeat(buf + n, sizeof buf - n, 42, 0, MAV_STATE_ACTIVE, NULL);
    buf[bad_at + 11] ^= 0xff;
    sfm_mavlink_rx_t rx;
    sfm_mavlink_rx_init(&rx, 0);
    int hbs = 0;
    int got = 0;
    for (size_t i = 0; i < n; i += 5) got += sfm_mavlink_parse(&rx, buf + i, n - i < 5 ? n - i : 5, on_msg, &hbs);
    CHECK(got == 2 && rx.n_msgs == 2 && hbs == 2, "parser wrapper: %d messages", got);
    CHECK(rx.n_fc_heartbeats == 1 && rx.fc_sysid == 1 && rx.fc_autopilot == MAV_AUTOPILOT_PX4,
          "fc heartbeats %u", rx.n_fc_heartbeats);
    CHECK(rx.n_errors >= 1, "parse errors counted %u", rx.n_errors);
}

static double qnorm(const double q[4]) { return sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]); }

static void test_frames(void) {
    const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, z3[3] = {0, 0, 0};
    double p[3], q[4];
    const double pbc[3] = {0.1, -0.05, 0.02};
    sfm_mavlink_cam_to_frd(I, z3, Rbc_fwd, pbc, p, q);
    CHECK(fabs(p[0]) + fabs(p[1]) + fabs(p[2]) < 1e-12 && fabs(q[0] - 1) < 1e-12, "identity at t0");
    /* pure forward camera motion -> +x FRD */
    const double pf[3] = {0, 0, 2.0};
    sfm_mavlink_cam_to_frd(I, pf, Rbc_fwd, pbc, p, q);
    CHECK(fabs(p[0] - 2.0) < 1e-12 && fabs(p[1]) < 1e-12 && fabs(p[2]) < 1e-12, "forward -> +x (%g %g %g)",
          p[0], p[1], p[2]);
    /* camera right (+x) -> +y, camera down (+y) -> +z */
    const double pr[3] = {0.5, 0.25, 0};
    sfm_mavlink_cam_to_frd(I, pr, Rbc_fwd, z3, p, q);
    CHECK(fabs(p[0]) < 1e-12 && fabs(p[1] - 0.5) < 1e-12 && fabs(p[2] - 0.25) < 1e-12, "right/down");
    /* camera yaw: rotation by a about the camera's y (down) axis -> body yaw a about z (down) */
    double a = 0.3, c = cos(a), s = sin(a);
    const double Ry[9] = {c, 0, s, 0, 1, 0, -s, 0, c};
    sfm_mavlink_cam_to_frd(Ry, z3, Rbc_fwd, z3, p, q);
    CHECK(fabs(q[0] - cos(a / 2)) < 1e-12 && fabs(q[3] - sin(a / 2)) < 1e-12 && fabs(q[1]) < 1e-12 &&
          fabs(q[2]) < 1e-12, "yaw about z-down: q = %g %g %g %g", q[0], q[1], q[2], q[3]);
    double r, pi, y;
    sfm_mavlink_quat_to_euler(q, &r, &pi, &y);
    CHECK(fabs(y - a) < 1e-12 && fabs(r) < 1e-12 && fabs(pi) < 1e-12, "euler yaw %g", y);
    /* with a lever arm, a rotation about the camera moves the body */
    sfm_mavlink_cam_to_frd(Ry, z3, Rbc_fwd, pbc, p, q);
    double ex = pbc[0] - (c * pbc[0] - s * pbc[1]), ey = pbc[1] - (s * pbc[0] + c * pbc[1]);
    CHECK(fabs(p[0] - ex) < 1e-12 && fabs(p[1] - ey) < 1e-12 && fabs(p[2]) < 1e-12, "lever arm");
    /* Shepperd robustness: 180-degree rotations and random ones; unit, w >= 0, round trip */
    const double R180x[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1}, R180z[9] = {-1, 0, 0, 0, -1, 0, 0, 0, 1};
    sfm_mavlink_quat_from_R(R180x, q);
    CHECK(fabs(fabs(q[1]) - 1) < 1e-12 && q[0] >= 0, "180 about x");
    sfm_mavlink_quat_from_R(R180z, q);
    CHECK(fabs(fabs(q[3]) - 1) < 1e-12 && q[0] >= 0, "180 about z");
    srand(4);
    int ok = 1;
    for (int k = 0; k < 1000; k++) {
        double u[4], nn = 0;
        for (int i = 0; i < 4; i++) { u[i] = (double)rand() / RAND_MAX - 0.5; nn += u[i] * u[i]; }
        nn = sqrt(nn);
        for (int i = 0; i < 4; i++) u[i] /= nn;
        double w = u[0], x = u[1], yy = u[2], z = u[3];
        double R[9] = {1 - 2 * (yy * yy + z * z), 2 * (x * yy - w * z), 2 * (x * z + w * yy),
                       2 * (x * yy + w * z), 1 - 2 * (x * x + z * z), 2 * (yy * z - w * x),
                       2 * (x * z - w * yy), 2 * (yy * z + w * x), 1 - 2 * (x * x + yy * yy)};
        sfm_mavlink_quat_from_R(R, q);
        double sg = w < 0 ? -1 : 1;
        double d = 0;
        for (int i = 0; i < 4; i++) d += fabs(q[i] - sg * u[i]);
        if (d > 1e-9 || q[0] < 0 || fabs(qnorm(q) - 1) > 1e-12) ok = 0;
    }
    CHECK(ok, "random rotations round trip, unit, w >= 0");
}

static void test_specs(void) {
    sfm_transport_t t;
    char err[256];
    /* a malformed spec is the caller's (usage) error; a valid spec the
     * system refuses (no device, not a terminal) is an output error */
    struct { const char *spec, *want; int code; } bad[] = {
        {"", "empty", SFM_TRANSPORT_ESPEC}, {"tcp:1.2.3.4:5", "unknown kind 'tcp'", SFM_TRANSPORT_ESPEC},
        {"udp:127.0.0.1", "udp:HOST:PORT", SFM_TRANSPORT_ESPEC},
        {"udp:127.0.0.1:0", "bad port", SFM_TRANSPORT_ESPEC}, {"udp:127.0.0.1:70000", "bad port", SFM_TRANSPORT_ESPEC},
        {"udp:example.com:14550", "not a numeric IPv4", SFM_TRANSPORT_ESPEC}, {"udp::14550", "udp:HOST:PORT", SFM_TRANSPORT_ESPEC},
        {"udpin:", "udpin:PORT", SFM_TRANSPORT_ESPEC}, {"udpin:abc", "bad port", SFM_TRANSPORT_ESPEC},
        {"serial:/dev/ttyS0", "serial:DEVICE:BAUD", SFM_TRANSPORT_ESPEC},
        {"serial:/dev/ttyS0:12345", "unsupported baud", SFM_TRANSPORT_ESPEC},
        {"serial:/nonexistent/tty:57600", "No such file", SFM_TRANSPORT_ESYS},
        {"serial::57600", "serial:DEVICE:BAUD", SFM_TRANSPORT_ESPEC},
        {"serial:/dev/null:115200", "not a terminal", SFM_TRANSPORT_ESYS},
        {"file:/nonexistent/dir/x.bin", "No such file", SFM_TRANSPORT_ESYS},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        int r = sfm_transport_open(&t, bad[i].spec, err, sizeof err);
        CHECK(r == bad[i].code && strstr(err, bad[i].want) != NULL, "spec '%s': r %d (want %d) err '%s'",
              bad[i].spec, r, bad[i].code, err);
    }
    CHECK(sfm_transport_send(&t, (const uint8_t *)"x", 1) == -1, "send on a closed transport");
}

static void sleep_ms(int ms) {
    struct timespec ts = {0, (long)ms * 1000000L};
    nanosleep(&ts, NULL);
}

static void test_udp(void) {
    sfm_transport_t in, out;
    char err[256], spec[64];
    int r = sfm_transport_open(&in, "udpin:127.0.0.1:0", err, sizeof err);
    CHECK(r == 0 && in.local_port != 0, "udpin open: %s", err);
    if (r) return;
    uint8_t buf[SFM_MAVLINK_MAX_FRAME];
    CHECK(sfm_transport_send(&in, buf, 10) == 0 && in.bytes_dropped == 10, "udpin without peer drops");
    snprintf(spec, sizeof spec, "udp:localhost:%u", in.local_port);
    r = sfm_transport_open(&out, spec, err, sizeof err);
    CHECK(r == 0, "udp open %s: %s", spec, err);
    if (r) { sfm_transport_close(&in); return; }
    uint8_t seq = 0;
    double p[3] = {1, 2, 3}, q[4] = {1, 0, 0, 0};
    size_t total = 0;
    for (int k = 0; k < 3; k++) {
        size_t n = sfm_mavlink_odometry(buf, sizeof buf, 1, 0, (uint64_t)k, p, q, NULL, NULL, NULL, NULL, 0, 50, &seq);
        CHECK(sfm_transport_send(&out, buf, n) == (int)n, "udp send");
        total += n;
    }
    size_t got = 0;
    int msgs = 0;
    mavlink_message_t m;
    for (int tries = 0; tries < 200 && got < total; tries++) {
        int k = sfm_transport_poll(&in);
        if (k > 0) { msgs += parse_all(in.rx, (size_t)k, &m, NULL); got += (size_t)k; }
        else sleep_ms(5);
    }
    CHECK(got == total && msgs == 3 && m.msgid == MAVLINK_MSG_ID_ODOMETRY, "udp: %zu of %zu bytes, %d msgs",
          got, total, msgs);
    CHECK(in.has_peer && in.bytes_received == total && out.bytes_sent == total, "udp counters");
    /* reply to the last sender */
    size_t n = sfm_mavlink_heartbeat(buf, sizeof buf, 1, 0, MAV_STATE_ACTIVE, &seq);
    CHECK(sfm_transport_send(&in, buf, n) == (int)n, "udpin reply");
    int back = 0;
    for (int tries = 0; tries < 200 && !back; tries++) {
        int k = sfm_transport_poll(&out);
        if (k > 0) back = parse_all(out.rx, (size_t)k, &m, NULL);
        else sleep_ms(5);
    }
    CHECK(back == 1 && m.msgid == MAVLINK_MSG_ID_HEARTBEAT && out.bytes_received == n, "udp reply received");
    sfm_transport_close(&out);
    sfm_transport_close(&in);
}

static void test_serial(void) {
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    CHECK(master >= 0, "posix_openpt");
    if (master < 0) return;
    CHECK(grantpt(master) == 0 && unlockpt(master) == 0, "grantpt/unlockpt");
    const char *name = ptsname(master);
    CHECK(name != NULL, "ptsname");
    if (!name) { close(master); return; }
    /* the master side raw too, so that it never echoes or translates */
    char spec[128], err[256];
    snprintf(spec, sizeof spec, "serial:%s:115200", name);
    sfm_transport_t t;
    int r = sfm_transport_open(&t, spec, err, sizeof err);
    CHECK(r == 0 && t.baud == 115200, "open %s: %s", spec, err);
    if (r) { close(master); return; }
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    uint8_t buf[SFM_MAVLINK_MAX_FRAME], in[4096];
    uint8_t seq = 0;
    double p[3] = {4, 5, 6}, q[4] = {0, 1, 0, 0};
    size_t n = sfm_mavlink_odometry(buf, sizeof buf, 1, 0, 77, p, q, NULL, NULL, NULL, NULL, 1, 10, &seq);
    CHECK(sfm_transport_send(&t, buf, n) == (int)n, "serial send");
    size_t got = 0;
    for (int tries = 0; tries < 200 && got < n; tries++) {
        sfm_transport_poll(&t);
        ssize_t k = read(master, in + got, sizeof in - got);
        if (k > 0) got += (size_t)k;
        else sleep_ms(5);
    }
    mavlink_message_t m;
    CHECK(got == n && parse_all(in, got, &m, NULL) == 1 && m.msgid == MAVLINK_MSG_ID_ODOMETRY,
          "serial: %zu of %zu bytes parsed", got, n);
    mavlink_odometry_t o;
    mavlink_msg_odometry_decode(&m, &o);
    CHECK(o.x == 4.f && o.z == 6.f && o.q[1] == 1.f && o.time_usec == 77, "serial odometry fields");
    /* input from the master side */
    size_t hn = sfm_mavlink_heartbeat(buf, sizeof buf, 9, 1, MAV_STATE_STANDBY, NULL);
    CHECK(write(master, buf, hn) == (ssize_t)hn, "master write");
    int rn = 0;
    for (int tries = 0; tries < 200 && rn == 0; tries++) { rn = sfm_transport_poll(&t); if (!rn) sleep_ms(5); }
    CHECK(rn == (int)hn && t.bytes_received == hn, "serial receive %d", rn);
    /* nobody reads the master: fill the kernel buffer and the ring until drops are counted */
    n = sfm_mavlink_odometry(buf, sizeof buf, 1, 0, 78, p, q, NULL, NULL, NULL, NULL, 1, 10, &seq);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    int k;
    for (k = 0; k < 100000 && t.bytes_dropped == 0; k++) sfm_transport_send(&t, buf, n);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double dt = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    CHECK(t.bytes_dropped == n && sfm_transport_pending(&t) > SFM_TRANSPORT_RING - n, "drops counted after %d sends (pending %zu)",
          k, sfm_transport_pending(&t));
    CHECK(dt < 2.0, "never blocked (%.3f s)", dt);
    printf("serial: %d frames before the first drop, %llu bytes sent, ring %zu\n", k,
           (unsigned long long)t.bytes_sent, sfm_transport_pending(&t));
    /* draining the master lets the ring flush again; the stream stays framed */
    uint64_t sent0 = t.bytes_sent;
    for (int tries = 0; tries < 50; tries++) {
        while (read(master, in, sizeof in) > 0) {}
        sfm_transport_poll(&t);
        if (sfm_transport_pending(&t) == 0) break;
    }
    CHECK(sfm_transport_pending(&t) == 0 && t.bytes_sent > sent0, "ring drained");
    sfm_transport_close(&t);
    close(master);
}

int main(void) {
    test_encoders();
    test_parser_wrapper();
    test_frames();
    test_specs();
    test_udp();
    test_serial();
    return CHECK_DONE("test_mavlink");
}
