/* sfm_transport.h - byte transports for the MAVLink output (issue 4).
 *
 * spec:
 *   udp:HOST:PORT      send to HOST:PORT (numeric IPv4 or "localhost") from
 *                      an ephemeral local port; replies arrive on the same
 *                      socket.
 *   udpin:PORT         bind 0.0.0.0:PORT and reply to the last sender;
 *   udpin:HOST:PORT    bind HOST:PORT (PORT 0: ephemeral, see local_port).
 *   serial:DEV:BAUD    a tty in raw mode (8N1, no flow control) at BAUD, one
 *                      of 9600 19200 38400 57600 115200 230400 460800 500000
 *                      576000 921600 1000000 1500000 2000000.
 *   file:PATH          every byte appended to a file (created or truncated):
 *                      a recording of the stream for tests and tools
 *                      (tests/fc/), not a link; nothing is received.
 * Nothing ever blocks: UDP datagrams that the socket refuses (or that have no
 * destination yet) are dropped and counted; serial bytes go through a bounded
 * ring of SFM_TRANSPORT_RING bytes flushed with non-blocking writes, and a
 * send that does not fit whole in the ring is dropped whole (so frames are
 * never cut) and counted.
 */
#ifndef SFM_TRANSPORT_H
#define SFM_TRANSPORT_H
#include <stddef.h>
#include <stdint.h>

#define SFM_TRANSPORT_RING 4096u /* serial output ring, bytes */
#define SFM_TRANSPORT_RX 2048u   /* input buffer filled by sfm_transport_poll */

typedef enum { SFM_TRANSPORT_NONE = 0, SFM_TRANSPORT_UDP, SFM_TRANSPORT_UDPIN,
               SFM_TRANSPORT_SERIAL, SFM_TRANSPORT_FILE } sfm_transport_kind_t;

typedef struct {
    sfm_transport_kind_t kind;
    int fd;
    /* UDP peer (network byte order); has_peer is 0 for udpin until a datagram arrives */
    uint32_t peer_addr;
    uint16_t peer_port;
    int has_peer;
    uint16_t local_port;     /* host byte order, after bind */
    unsigned baud;           /* serial */
    /* serial output ring */
    uint8_t ring[SFM_TRANSPORT_RING];
    size_t ring_head, ring_len;
    /* input of the last poll */
    uint8_t rx[SFM_TRANSPORT_RX];
    size_t rx_len;
    /* counters */
    uint64_t bytes_sent;     /* handed to the kernel */
    uint64_t bytes_dropped;  /* refused: ring full, socket full, no peer, error */
    uint64_t bytes_received;
} sfm_transport_t;

/* 0 on success; SFM_TRANSPORT_ESPEC (the spec is malformed: a usage or
 * configuration error) or SFM_TRANSPORT_ESYS (the system refused a valid
 * spec: no such device, not a terminal, port in use: an output error), each
 * with a message naming the problem in err. */
#define SFM_TRANSPORT_ESPEC (-1)
#define SFM_TRANSPORT_ESYS (-2)
int sfm_transport_open(sfm_transport_t *t, const char *spec, char *err, size_t errlen);
/* Queue or send n bytes; returns n if accepted, 0 if dropped (counted), -1 if
 * the transport is not open. */
int sfm_transport_send(sfm_transport_t *t, const uint8_t *buf, size_t n);
/* Flush pending serial bytes, then read what input is available into t->rx
 * (t->rx_len); returns the count read (0: none), -1 on a hard error. */
int sfm_transport_poll(sfm_transport_t *t);
/* Bytes waiting in the serial ring. */
size_t sfm_transport_pending(const sfm_transport_t *t);
void sfm_transport_close(sfm_transport_t *t);
#endif
