/*
 * cranefmu native wrappers: what the FMI 2.0 guard (fmi2_guard.c) and the FMI 3.0 wrapper
 * (fmi3_wrapper.c) share, independent of the FMI version: the registry of live pointers
 * (instances and FMU states a host passes are used only if listed), the '%'-escaping of
 * finished log texts, and the header of serialized FMU states (magic, format version, the
 * FMU's GUID or instantiation token, the wrapper's state, payload length, FNV-1a checksum),
 * verified by state_header_ok before any payload byte is decoded.
 *
 * Included (not linked) by both, before their own code; needs <pthread.h>, <stdint.h>,
 * <stdio.h>, <stdlib.h>, <string.h>.
 */

/* Live instances and FMU states: a pointer a host passes is used only if it is listed. */
typedef struct Node { void *p; struct Node *next; } Node;
static Node *live_instances, *live_states;
static pthread_mutex_t live_lock = PTHREAD_MUTEX_INITIALIZER;

static void live_add(Node **list, void *p) {
    Node *n = malloc(sizeof *n);
    if (n == NULL) return;
    pthread_mutex_lock(&live_lock);
    n->p = p;
    n->next = *list;
    *list = n;
    pthread_mutex_unlock(&live_lock);
}

static int live_has(Node **list, const void *p) {
    if (p == NULL) return 0;
    pthread_mutex_lock(&live_lock);
    Node *n = *list;
    while (n != NULL && n->p != p) n = n->next;
    pthread_mutex_unlock(&live_lock);
    return n != NULL;
}

static void live_remove(Node **list, const void *p) {
    pthread_mutex_lock(&live_lock);
    for (Node **q = list; *q != NULL; q = &(*q)->next)
        if ((*q)->p == p) {
            Node *n = *q;
            *q = n->next;
            free(n);
            break;
        }
    pthread_mutex_unlock(&live_lock);
}

/* The text with '%' doubled (malloc'd, NULL without memory): hosts get finished text as
 * the format with no arguments, which printf-style hosts print right and hosts that cannot
 * read variable arguments (ctypes callbacks such as fmpy's) still get whole. */
static char *escape_percent(const char *text) {
    size_t n = 0;
    for (const char *p = text; *p; ++p) n += (*p == '%') ? 2 : 1;
    char *escaped = malloc(n + 1);
    if (escaped == NULL) return NULL;
    char *q = escaped;
    for (const char *p = text; *p; ++p) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    return escaped;
}

/* Serialized state: header (little-endian, as the Linux targets) then pythonfmu's payload. */
#define STATE_MAGIC "CRANEFMU"
#define STATE_FORMAT 1u
typedef struct {
    char magic[8];
    uint32_t format, header_size;
    char guid[64];
    uint32_t state, stop_defined;
    double t_start, t_stop, time;
    uint64_t payload_size;
    uint64_t checksum; /* FNV-1a 64 of the header (this field zero) and the payload */
} StateHeader;

static uint64_t fnv1a(uint64_t h, const void *data, size_t n) {
    const unsigned char *p = data;
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

static uint64_t state_checksum(const StateHeader *hd, const void *payload, size_t n) {
    StateHeader copy = *hd;
    copy.checksum = 0;
    return fnv1a(fnv1a(14695981039346656037ull, &copy, sizeof copy), payload, n);
}

/* Whether bytes[0, size) is a serialized state of the FMU with this GUID; the header in *hd.
 * Otherwise 0 with the reason in why (a sentence without the function name). */
static int state_header_ok(const void *bytes, size_t size, const char *guid, StateHeader *hd,
                           char *why, size_t whysize) {
    if (size < sizeof *hd) {
        snprintf(why, whysize, "%zu bytes are not a cranefmu FMU state (at least %zu: header "
                 "and payload); truncated?", size, sizeof *hd);
        return 0;
    }
    memcpy(hd, bytes, sizeof *hd);
    if (memcmp(hd->magic, STATE_MAGIC, 8) != 0) {
        snprintf(why, whysize, "the bytes are not a serialized cranefmu FMU state (no '%s' "
                 "magic at the start)", STATE_MAGIC);
        return 0;
    }
    if (hd->format != STATE_FORMAT || hd->header_size != sizeof *hd) {
        snprintf(why, whysize, "state format version %u (header %u bytes); this FMU reads "
                 "version %u (%zu bytes): the state comes from another version of cranefmu",
                 hd->format, hd->header_size, STATE_FORMAT, sizeof *hd);
        return 0;
    }
    hd->guid[sizeof hd->guid - 1] = '\0';
    if (strcmp(hd->guid, guid) != 0) {
        snprintf(why, whysize, "the state belongs to the FMU with GUID '%s', this FMU's GUID "
                 "is '%s': a state from another FMU or another build of this one", hd->guid,
                 guid);
        return 0;
    }
    if (hd->payload_size != size - sizeof *hd) {
        snprintf(why, whysize, "%zu bytes, but the header announces %llu: truncated or "
                 "padded state", size, (unsigned long long)(hd->payload_size + sizeof *hd));
        return 0;
    }
    if (hd->checksum != state_checksum(hd, (const char *)bytes + sizeof *hd, size - sizeof *hd)) {
        snprintf(why, whysize, "checksum mismatch: the serialized state is corrupted");
        return 0;
    }
    return 1;
}
