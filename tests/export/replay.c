/* Replays a `rise-pso simulate` CSV through an exported law (tests/export_c.rs): at every
 * controller sample (row i, i a multiple of the steps per sample) it calls rise_pso_step with
 * what the controller measured there (q_meas/qdot_meas where the CSV has them, else q/qdot)
 * and the reference, and compares the torque with the CSV's torque held over the next step
 * (row i + 1). Prints "samples K max_rel R" (R: the largest |tau_c - tau_sim| / max(|tau_sim|,
 * 1e-300) over every joint and sample) and exits 0, or prints why it could not and exits 1.
 * Usage: replay TRAJECTORY.csv STEPS_PER_SAMPLE; compiled with -I the export's folder. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "law.h"

#define MAX_COLS 256
#define MAX_LINE 65536

static int find(char names[][32], int ncols, const char *prefix, int j) {
    char want[32];
    int c;
    snprintf(want, sizeof want, "%s_%d", prefix, j + 1);
    for (c = 0; c < ncols; ++c) {
        if (strcmp(names[c], want) == 0) {
            return c;
        }
    }
    return -1;
}

static int split(char *line, double *v) {
    int n = 0;
    char *tok = strtok(line, ",\n");
    while (tok && n < MAX_COLS) {
        v[n++] = strtod(tok, NULL);
        tok = strtok(NULL, ",\n");
    }
    return n;
}

int main(int argc, char **argv) {
    static char line[MAX_LINE];
    static char names[MAX_COLS][32];
    static double prev[MAX_COLS], row[MAX_COLS];
    int ncols = 0, i, j, steps, have_prev = 0, samples = 0;
    int cq[RISE_PSO_N], cqd[RISE_PSO_N], cdes[RISE_PSO_N], cdes_dot[RISE_PSO_N], ctau[RISE_PSO_N];
    double q[RISE_PSO_N], qdot[RISE_PSO_N], q_d[RISE_PSO_N], qdot_d[RISE_PSO_N], tau[RISE_PSO_N];
    double pending[RISE_PSO_N], max_rel = 0.0;
    int pending_ok = 0;
    rise_pso_state s;
    FILE *f;
    char *tok;
    if (argc != 3) {
        fprintf(stderr, "usage: replay TRAJECTORY.csv STEPS_PER_SAMPLE\n");
        return 1;
    }
    steps = atoi(argv[2]);
    f = fopen(argv[1], "r");
    if (!f || !fgets(line, sizeof line, f) || steps < 1) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 1;
    }
    for (tok = strtok(line, ",\n"); tok && ncols < MAX_COLS; tok = strtok(NULL, ",\n")) {
        snprintf(names[ncols++], 32, "%s", tok);
    }
    for (j = 0; j < RISE_PSO_N; ++j) {
        int meas = find(names, ncols, "q_meas", j) >= 0;
        cq[j] = find(names, ncols, meas ? "q_meas" : "q", j);
        cqd[j] = find(names, ncols, meas ? "qdot_meas" : "qdot", j);
        cdes[j] = find(names, ncols, "q_des", j);
        cdes_dot[j] = find(names, ncols, "qdot_des", j);
        ctau[j] = find(names, ncols, "tau", j);
        if (cq[j] < 0 || cqd[j] < 0 || cdes[j] < 0 || cdes_dot[j] < 0 || ctau[j] < 0) {
            fprintf(stderr, "joint %d: a column is missing\n", j + 1);
            return 1;
        }
    }
    rise_pso_init(&s);
    for (i = 0; fgets(line, sizeof line, f); ++i) {
        if (split(line, row) != ncols) {
            fprintf(stderr, "row %d: not %d columns\n", i, ncols);
            return 1;
        }
        if (pending_ok) {
            /* The torque held over the step that ends at this row. */
            for (j = 0; j < RISE_PSO_N; ++j) {
                double want = row[ctau[j]];
                double d = fabs(pending[j] - want) / fmax(fabs(want), 1e-300);
                if (pending[j] != want && d > max_rel) {
                    max_rel = d;
                }
                if (isnan(pending[j]) != isnan(want)) {
                    max_rel = INFINITY;
                }
            }
            pending_ok = 0;
            ++samples;
        }
        if (i % steps == 0) {
            for (j = 0; j < RISE_PSO_N; ++j) {
                q[j] = row[cq[j]];
                qdot[j] = row[cqd[j]];
                q_d[j] = row[cdes[j]];
                qdot_d[j] = row[cdes_dot[j]];
            }
            rise_pso_step(&s, q, qdot, q_d, qdot_d, tau);
            memcpy(pending, tau, sizeof tau);
            pending_ok = 1;
        }
        memcpy(prev, row, sizeof row);
        have_prev = 1;
    }
    (void)have_prev;
    (void)prev;
    fclose(f);
    printf("samples %d max_rel %.3e\n", samples, max_rel);
    return 0;
}
