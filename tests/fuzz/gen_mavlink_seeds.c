/* gen_mavlink_seeds.c - the mavlink_rx seed corpus from the project's own
 * encoders (make -f tests/fuzz/fuzz.mk fuzz-seeds; the output is committed
 * in tests/fuzz/corpus/mavlink_rx/). Usage: gen_mavlink_seeds OUTDIR */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sfm_mavlink.h"

static void put(const char *dir, const char *name, const uint8_t *b, size_t n)
{
    char p[1024];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    FILE *f = fopen(p, "wb");
    if (!f || fwrite(b, 1, n, f) != n || fclose(f) != 0) {
        perror(p);
        exit(1);
    }
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s OUTDIR\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    uint8_t buf[4 * SFM_MAVLINK_MAX_FRAME], seq = 0;
    size_t n;
    const double p[3] = { 0.5, -0.25, 1.0 }, q[4] = { 1, 0, 0, 0 }, v[3] = { 0.1, 0.2, -0.3 }, w[3] = { 0.01, 0, 0 };
    double pc[21], vc[21];
    for (int i = 0; i < 21; i++) pc[i] = vc[i] = i == 0 || i == 6 || i == 11 || i == 15 || i == 18 || i == 20 ? 1e-2 : 0.0;

    n = sfm_mavlink_heartbeat(buf, sizeof buf, 1, 0, 4, &seq);
    put(dir, "heartbeat_vio", buf, n);
    n = sfm_mavlink_heartbeat(buf, sizeof buf, 1, 1, 3, &seq); /* compid 1: counted as a flight controller's */
    put(dir, "heartbeat_compid1", buf, n);
    n = sfm_mavlink_odometry(buf, sizeof buf, 1, 0, 123456789ull, p, q, v, w, pc, vc, 0, 87, &seq);
    put(dir, "odometry_full", buf, n);
    n = sfm_mavlink_odometry(buf, sizeof buf, 42, 197, 1, p, q, NULL, NULL, NULL, NULL, 3, -1, &seq);
    put(dir, "odometry_unknowns", buf, n);
    n = sfm_mavlink_vision_position(buf, sizeof buf, 1, 0, 1000, p, q, pc, 1, &seq);
    put(dir, "vision_position", buf, n);
    n = sfm_mavlink_named_float(buf, sizeof buf, 1, 0, 5000, "tag_err", 0.03f, &seq);
    put(dir, "named_float", buf, n);

    /* a stream: heartbeat, garbage, odometry, a truncated heartbeat */
    size_t k = 0;
    k += sfm_mavlink_heartbeat(buf + k, sizeof buf - k, 1, 1, 4, &seq);
    memcpy(buf + k, "\x00\xfd\x05garbage\xfe", 11);
    k += 11;
    k += sfm_mavlink_odometry(buf + k, sizeof buf - k, 1, 0, 99, p, q, v, w, pc, vc, 0, 50, &seq);
    n = sfm_mavlink_heartbeat(buf + k, sizeof buf - k, 1, 0, 4, &seq);
    k += n / 2;
    put(dir, "stream_mixed", buf, k);

    /* a clean stream: FC heartbeat, ours, odometry */
    k = 0;
    k += sfm_mavlink_heartbeat(buf + k, sizeof buf - k, 1, 1, 4, &seq);
    k += sfm_mavlink_heartbeat(buf + k, sizeof buf - k, 2, 0, 4, &seq);
    k += sfm_mavlink_odometry(buf + k, sizeof buf - k, 2, 0, 7, p, q, NULL, w, NULL, vc, 1, 10, &seq);
    put(dir, "stream_clean", buf, k);

    /* a corrupted CRC */
    n = sfm_mavlink_heartbeat(buf, sizeof buf, 1, 0, 4, &seq);
    buf[n - 1] ^= 0xff;
    put(dir, "heartbeat_bad_crc", buf, n);
    return 0;
}
