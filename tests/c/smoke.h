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

#endif
