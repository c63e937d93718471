/* The check macros shared by the C smoke test's files (smoke.c, smoke_dbn.c, ...):
 * every file counts into the same totals, which smoke.c's main reports. */
#ifndef LDF_SMOKE_H
#define LDF_SMOKE_H

#include "ldf.h"

#include <stdio.h>

extern int failures;
extern int checks;

#define CHECK(cond)                                                              \
    do {                                                                         \
        ++checks;                                                                \
        if (!(cond)) {                                                           \
            ++failures;                                                          \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                        \
    } while (0)

/* The status must be `want`, and the thread's message must mention `word`. */
#define EXPECT_ERR(call, want, word) expect_err((call), (want), (word), __FILE__, __LINE__, #call)

void expect_err(LdfStatus got, LdfStatus want, const char *word, const char *file, int line,
                const char *text);

/* File helpers for the model-file tests (defined in smoke_dbn.c): the size of a file
 * (0 if unreadable), and a copy of its first `len` bytes with byte `flip` (if < len)
 * changed, for truncated and corrupted files. */
size_t file_size(const char *path);
int copy_prefix(const char *from, const char *to, size_t len, size_t flip);

#endif
