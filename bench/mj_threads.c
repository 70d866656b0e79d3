/* MuJoCo's own scaling on two cores, without hammerlab: a planning-like loop
 * on a scene (N rollouts of S mj_steps from one start state, then K steps of
 * the system itself), its rollouts taken one at a time by the runners, on one
 * thread or on two (the calling thread and one helper started per planning
 * step). What the cores allow a predictive-sampling planner on this machine.
 *
 *   cc -O2 bench/mj_threads.c -o /tmp/mj_threads -lmujoco -pthread
 *   /tmp/mj_threads SCENE.xml PLANS N S K THREADS
 *
 * Each rollout's controls are a fixed pseudo-random sequence within the
 * actuators' ctrlrange (candidate i's the same on any number of threads), so
 * the work is the same for 1 and 2 threads. Prints the wall time. */
#include <mujoco/mujoco.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static mjModel *m;
static mjData *start;
static int steps, n_rollouts;
static atomic_int next_rollout;

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

static void rollout(mjData *d, int c) {
  d->time = start->time;
  mju_copy(d->qpos, start->qpos, m->nq);
  mju_copy(d->qvel, start->qvel, m->nv);
  mju_copy(d->act, start->act, m->na);
  mju_copy(d->qacc_warmstart, start->qacc_warmstart, m->nv);
  unsigned s = 7919u * (unsigned)c + 1u;
  for (int k = 0; k < steps; k++) {
    for (int i = 0; i < m->nu; i++) {
      s = s * 1103515245u + 12345u;
      double u = (s >> 8) / 16777216.0, lo = m->actuator_ctrlrange[2 * i], hi = m->actuator_ctrlrange[2 * i + 1];
      d->ctrl[i] = m->actuator_ctrllimited[i] ? lo + (hi - lo) * u : 0.0;
    }
    mj_step(m, d);
  }
}

static void take_rollouts(mjData *d) {
  for (;;) {
    int i = atomic_fetch_add(&next_rollout, 1);
    if (i >= n_rollouts) return;
    rollout(d, i);
  }
}

static void *helper(void *d) {
  take_rollouts(d);
  return NULL;
}

int main(int argc, char **argv) {
  if (argc != 7) {
    fprintf(stderr, "usage: %s SCENE.xml PLANS N S K THREADS(1|2)\n", argv[0]);
    return 2;
  }
  char err[1000];
  m = mj_loadXML(argv[1], NULL, err, sizeof err);
  if (!m) {
    fprintf(stderr, "%s: %s\n", argv[1], err);
    return 1;
  }
  int plans = atoi(argv[2]), sys = atoi(argv[5]), threads = atoi(argv[6]);
  n_rollouts = atoi(argv[3]);
  steps = atoi(argv[4]);
  start = mj_makeData(m);
  for (int i = 0; i < 200; i++) mj_step(m, start);
  mjData *mine = mj_makeData(m), *theirs = mj_makeData(m);
  double t0 = now();
  for (int p = 0; p < plans; p++) {
    atomic_store(&next_rollout, 0);
    if (threads == 1) {
      take_rollouts(mine);
    } else {
      pthread_t t;
      pthread_create(&t, NULL, helper, theirs);
      take_rollouts(mine);
      pthread_join(t, NULL);
    }
    for (int k = 0; k < sys; k++) mj_step(m, start);
  }
  printf("%s: %d planning steps of %d rollouts x %d mj_steps, %d thread(s): %.3f s\n", argv[1], plans, n_rollouts,
         steps, threads, now() - t0);
  mj_deleteData(theirs);
  mj_deleteData(mine);
  mj_deleteData(start);
  mj_deleteModel(m);
  return 0;
}
