/* transport.c - UDP and serial transports (see include/sfm_transport.h). */
#define _DEFAULT_SOURCE 1 /* the non-POSIX baud rates above 38400 */
#include "sfm_transport.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

static int vfail(int code, char *err, size_t errlen, const char *fmt, va_list ap) {
    if (err && errlen) vsnprintf(err, errlen, fmt, ap);
    return code;
}
/* The spec itself is wrong (a usage error). */
static int fail(char *err, size_t errlen, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    int r = vfail(SFM_TRANSPORT_ESPEC, err, errlen, fmt, ap);
    va_end(ap);
    return r;
}
/* The spec is fine but the system refused it: a device that is missing or
 * not a terminal, a port in use (an output error). */
static int fail_sys(char *err, size_t errlen, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    int r = vfail(SFM_TRANSPORT_ESYS, err, errlen, fmt, ap);
    va_end(ap);
    return r;
}

static int parse_port(const char *s, uint16_t *port, int allow_zero) {
    if (!s || !*s) return -1;
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || *end || v < (allow_zero ? 0 : 1) || v > 65535) return -1;
    *port = (uint16_t)v;
    return 0;
}

/* numeric IPv4 or "localhost" -> network byte order */
static int parse_host(const char *s, uint32_t *addr) {
    struct in_addr a;
    if (strcmp(s, "localhost") == 0) s = "127.0.0.1";
    if (inet_pton(AF_INET, s, &a) != 1) return -1;
    *addr = a.s_addr;
    return 0;
}

static int set_nonblock(int fd) {
    int fl = fcntl(fd, F_GETFL, 0);
    return fl < 0 ? -1 : fcntl(fd, F_SETFL, fl | O_NONBLOCK);
}

static const struct { unsigned baud; speed_t code; } bauds[] = {
    {9600, B9600}, {19200, B19200}, {38400, B38400}, {57600, B57600}, {115200, B115200},
    {230400, B230400}, {460800, B460800}, {500000, B500000}, {576000, B576000},
    {921600, B921600}, {1000000, B1000000}, {1500000, B1500000}, {2000000, B2000000},
};

static int open_udp(sfm_transport_t *t, int in, const char *host, const char *port, char *err,
                    size_t errlen, const char *spec) {
    uint32_t addr = htonl(INADDR_ANY);
    uint16_t p;
    if (host && parse_host(host, &addr) != 0)
        return fail(err, errlen, "transport '%s': host '%s' is not a numeric IPv4 address or localhost",
                    spec, host);
    if (parse_port(port, &p, in) != 0)
        return fail(err, errlen, "transport '%s': bad port '%s' (expected %s..65535)", spec, port,
                    in ? "0" : "1");
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) return fail_sys(err, errlen, "transport '%s': socket: %s", spec, strerror(errno));
    struct sockaddr_in sa;
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    if (in) {
        sa.sin_addr.s_addr = addr;
        sa.sin_port = htons(p);
    } else {
        sa.sin_addr.s_addr = htonl(INADDR_ANY);
        sa.sin_port = 0;
        t->peer_addr = addr;
        t->peer_port = htons(p);
        t->has_peer = 1;
    }
    if (bind(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        int e = errno;
        close(fd);
        return fail_sys(err, errlen, "transport '%s': bind: %s", spec, strerror(e));
    }
    socklen_t sl = sizeof sa;
    if (getsockname(fd, (struct sockaddr *)&sa, &sl) == 0) t->local_port = ntohs(sa.sin_port);
    if (set_nonblock(fd) != 0) {
        int e = errno;
        close(fd);
        return fail_sys(err, errlen, "transport '%s': fcntl: %s", spec, strerror(e));
    }
    t->fd = fd;
    t->kind = in ? SFM_TRANSPORT_UDPIN : SFM_TRANSPORT_UDP;
    return 0;
}

static int open_serial(sfm_transport_t *t, const char *rest, char *err, size_t errlen,
                       const char *spec) {
    /* DEV:BAUD, DEV may itself hold no ':' */
    const char *colon = strrchr(rest, ':');
    if (!colon || colon == rest)
        return fail(err, errlen, "transport '%s': expected serial:DEVICE:BAUD", spec);
    char dev[256];
    size_t dl = (size_t)(colon - rest);
    if (dl >= sizeof dev) return fail(err, errlen, "transport '%s': device path too long", spec);
    memcpy(dev, rest, dl);
    dev[dl] = 0;
    const char *bs = colon + 1;
    char *end;
    errno = 0;
    unsigned long b = strtoul(bs, &end, 10);
    speed_t code = 0;
    int found = 0;
    if (*bs && !*end && !errno)
        for (size_t i = 0; i < sizeof bauds / sizeof bauds[0]; i++)
            if (bauds[i].baud == b) { code = bauds[i].code; found = 1; }
    if (!found)
        return fail(err, errlen,
                    "transport '%s': unsupported baud rate '%s' (one of 9600 19200 38400 57600 "
                    "115200 230400 460800 500000 576000 921600 1000000 1500000 2000000)",
                    spec, bs);
    int fd = open(dev, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd < 0) return fail_sys(err, errlen, "transport '%s': open %s: %s", spec, dev, strerror(errno));
    struct termios tio;
    if (tcgetattr(fd, &tio) != 0) {
        int e = errno;
        close(fd);
        return fail_sys(err, errlen, "transport '%s': %s is not a terminal: %s", spec, dev, strerror(e));
    }
    /* raw mode, as cfmakeraw, 8N1, receiver on, no modem control, no flow control */
    tio.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON |
                               IXOFF | IXANY | INPCK);
    tio.c_oflag &= ~(tcflag_t)OPOST;
    tio.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    tio.c_cflag &= ~(tcflag_t)(CSIZE | PARENB | CSTOPB | CRTSCTS);
    tio.c_cflag |= (tcflag_t)(CS8 | CREAD | CLOCAL);
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    if (cfsetispeed(&tio, code) != 0 || cfsetospeed(&tio, code) != 0 ||
        tcsetattr(fd, TCSANOW, &tio) != 0) {
        int e = errno;
        close(fd);
        return fail_sys(err, errlen, "transport '%s': cannot configure %s: %s", spec, dev, strerror(e));
    }
    /* tcsetattr succeeds when the driver changed anything: a UART that cannot
     * make the rate (a 16550 tops out at 115200) silently runs slower, and the
     * stream backs up. Read it back. */
    struct termios got;
    if (tcgetattr(fd, &got) == 0 && cfgetospeed(&got) != code) {
        unsigned have = 0;
        for (size_t i = 0; i < sizeof bauds / sizeof bauds[0]; i++)
            if (bauds[i].code == cfgetospeed(&got)) have = bauds[i].baud;
        close(fd);
        return fail_sys(err, errlen, "transport '%s': %s cannot run at %lu baud (the driver set %u)", spec, dev, b, have);
    }
    t->fd = fd;
    t->baud = (unsigned)b;
    t->kind = SFM_TRANSPORT_SERIAL;
    return 0;
}

int sfm_transport_open(sfm_transport_t *t, const char *spec, char *err, size_t errlen) {
    memset(t, 0, sizeof *t);
    t->fd = -1;
    if (err && errlen) err[0] = 0;
    if (!spec || !*spec)
        return fail(err, errlen, "transport: empty spec (udp:HOST:PORT, udpin:PORT or serial:DEV:BAUD)");
    char buf[300];
    if (strlen(spec) >= sizeof buf) return fail(err, errlen, "transport: spec too long");
    strcpy(buf, spec);
    if (strncmp(buf, "udp:", 4) == 0) {
        char *host = buf + 4, *c = strchr(host, ':');
        if (!c || c == host || strchr(c + 1, ':'))
            return fail(err, errlen, "transport '%s': expected udp:HOST:PORT", spec);
        *c = 0;
        return open_udp(t, 0, host, c + 1, err, errlen, spec);
    }
    if (strncmp(buf, "udpin:", 6) == 0) {
        char *a = buf + 6, *c = strchr(a, ':');
        if (!*a) return fail(err, errlen, "transport '%s': expected udpin:PORT or udpin:HOST:PORT", spec);
        if (!c) return open_udp(t, 1, NULL, a, err, errlen, spec);
        if (c == a || strchr(c + 1, ':'))
            return fail(err, errlen, "transport '%s': expected udpin:PORT or udpin:HOST:PORT", spec);
        *c = 0;
        return open_udp(t, 1, a, c + 1, err, errlen, spec);
    }
    if (strncmp(buf, "serial:", 7) == 0) return open_serial(t, buf + 7, err, errlen, spec);
    if (strncmp(buf, "file:", 5) == 0) {
        if (!buf[5]) return fail(err, errlen, "transport '%s': expected file:PATH", spec);
        int fd = open(buf + 5, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        if (fd < 0) return fail_sys(err, errlen, "transport '%s': %s", spec, strerror(errno));
        t->fd = fd;
        t->kind = SFM_TRANSPORT_FILE;
        return 0;
    }
    const char *c = strchr(spec, ':');
    int kl = c ? (int)(c - spec) : (int)strlen(spec);
    return fail(err, errlen, "transport '%s': unknown kind '%.*s' (udp, udpin, serial or file)", spec, kl, spec);
}

static void ring_flush(sfm_transport_t *t) {
    while (t->ring_len > 0) {
        size_t chunk = t->ring_len;
        if (t->ring_head + chunk > SFM_TRANSPORT_RING) chunk = SFM_TRANSPORT_RING - t->ring_head;
        ssize_t w = write(t->fd, t->ring + t->ring_head, chunk);
        if (w <= 0) {
            if (w < 0 && errno == EINTR) continue;
            return; /* EAGAIN or error: keep the bytes for the next poll */
        }
        t->ring_head = (t->ring_head + (size_t)w) % SFM_TRANSPORT_RING;
        t->ring_len -= (size_t)w;
        t->bytes_sent += (uint64_t)w;
    }
    t->ring_head = 0;
}

int sfm_transport_send(sfm_transport_t *t, const uint8_t *buf, size_t n) {
    if (!t || t->fd < 0) return -1;
    if (n == 0) return 0;
    if (t->kind == SFM_TRANSPORT_FILE) {   /* a recording: every byte, in order */
        size_t done = 0;
        while (done < n) {
            ssize_t w = write(t->fd, buf + done, n - done);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) { t->bytes_dropped += n - done; return done ? (int)done : 0; }
            done += (size_t)w;
        }
        t->bytes_sent += n;
        return (int)n;
    }
    if (t->kind == SFM_TRANSPORT_SERIAL) {
        if (n > SFM_TRANSPORT_RING - t->ring_len) ring_flush(t);
        if (n > SFM_TRANSPORT_RING - t->ring_len) {
            t->bytes_dropped += n;
            return 0;
        }
        size_t tail = (t->ring_head + t->ring_len) % SFM_TRANSPORT_RING;
        size_t first = n < SFM_TRANSPORT_RING - tail ? n : SFM_TRANSPORT_RING - tail;
        memcpy(t->ring + tail, buf, first);
        memcpy(t->ring, buf + first, n - first);
        t->ring_len += n;
        ring_flush(t);
        return (int)n;
    }
    if (!t->has_peer) {
        t->bytes_dropped += n;
        return 0;
    }
    struct sockaddr_in sa;
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    sa.sin_addr.s_addr = t->peer_addr;
    sa.sin_port = t->peer_port;
    ssize_t w;
    do {
        w = sendto(t->fd, buf, n, MSG_DONTWAIT, (struct sockaddr *)&sa, sizeof sa);
    } while (w < 0 && errno == EINTR);
    if (w != (ssize_t)n) { /* EAGAIN, ECONNREFUSED (from an earlier ICMP), ... */
        t->bytes_dropped += n;
        return 0;
    }
    t->bytes_sent += n;
    return (int)n;
}

int sfm_transport_poll(sfm_transport_t *t) {
    if (!t || t->fd < 0) return -1;
    t->rx_len = 0;
    if (t->kind == SFM_TRANSPORT_FILE) return 0;
    if (t->kind == SFM_TRANSPORT_SERIAL) {
        ring_flush(t);
        for (;;) {
            ssize_t r = read(t->fd, t->rx + t->rx_len, SFM_TRANSPORT_RX - t->rx_len);
            if (r < 0 && errno == EINTR) continue;
            if (r < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
            if (r < 0) return t->rx_len ? (int)t->rx_len : -1;
            if (r == 0) break;
            t->rx_len += (size_t)r;
            t->bytes_received += (uint64_t)r;
            if (t->rx_len == SFM_TRANSPORT_RX) break;
        }
        return (int)t->rx_len;
    }
    /* UDP: whole datagrams while they fit */
    for (;;) {
        struct sockaddr_in from;
        socklen_t fl = sizeof from;
        ssize_t r = recvfrom(t->fd, t->rx + t->rx_len, SFM_TRANSPORT_RX - t->rx_len, MSG_DONTWAIT,
                             (struct sockaddr *)&from, &fl);
        if (r < 0 && errno == EINTR) continue;
        if (r < 0) break; /* EAGAIN, or ECONNREFUSED from an earlier send: nothing to read */
        t->rx_len += (size_t)r;
        t->bytes_received += (uint64_t)r;
        if (t->kind == SFM_TRANSPORT_UDPIN && fl >= sizeof from && from.sin_family == AF_INET) {
            t->peer_addr = from.sin_addr.s_addr;
            t->peer_port = from.sin_port;
            t->has_peer = 1;
        }
        if (SFM_TRANSPORT_RX - t->rx_len < 300) break; /* room for one more MAVLink frame */
    }
    return (int)t->rx_len;
}

size_t sfm_transport_pending(const sfm_transport_t *t) { return t ? t->ring_len : 0; }

void sfm_transport_close(sfm_transport_t *t) {
    if (!t) return;
    if (t->fd >= 0) {
        if (t->kind == SFM_TRANSPORT_SERIAL) {
            ring_flush(t);
            /* let the UART send what the kernel holds (bounded: 2 s), so a
             * clean stop does not cut the last messages */
            for (int i = 0; i < 200; i++) {
                int q = 0;
                if (ioctl(t->fd, TIOCOUTQ, &q) != 0 || q <= 0) break;
                struct timespec ts = { 0, 10000000 };
                nanosleep(&ts, NULL);
                if (t->ring_len) ring_flush(t);
            }
        }
        close(t->fd);
    }
    t->fd = -1;
    t->kind = SFM_TRANSPORT_NONE;
}
