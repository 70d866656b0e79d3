/* hammerlab C shim over MuJoCo 2.2.2 and OSMesa.
 *
 * Compiled by build.rs against the system headers, so every struct offset read
 * here is the one the installed library uses. Rust sees only opaque pointers,
 * plain ints/doubles and the functions below (declared again in src/sim/ffi.rs).
 *
 * Error handling: MuJoCo's default mju_user_error prints and exit()s. We install
 * a handler that copies the message into a thread-local buffer and longjmp()s
 * back to the guarded call (hl_call / hl_load_xml / hl_make_data). After such a
 * jump the mjData may be inconsistent; the Rust side marks it poisoned.
 */
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <GL/osmesa.h>
#include <mujoco/mujoco.h>

static __thread jmp_buf *hl_jmp = NULL;
static __thread char hl_errmsg[1024];
static __thread char hl_warnmsg[1024];

static void hl_error_handler(const char *msg) {
  snprintf(hl_errmsg, sizeof hl_errmsg, "%s", msg);
  if (hl_jmp) longjmp(*hl_jmp, 1);
  fprintf(stderr, "hammerlab: unrecoverable MuJoCo error outside a guarded call: %s\n", msg);
  abort();
}

/* Warnings are counted in d->warning[] anyway; keep the text quiet and
 * available instead of writing MUJOCO_LOG.TXT and printing to stdout. */
static void hl_warning_handler(const char *msg) {
  snprintf(hl_warnmsg, sizeof hl_warnmsg, "%s", msg);
}

void hl_install_handlers(void) {
  mju_user_error = hl_error_handler;
  mju_user_warning = hl_warning_handler;
}

int hl_version(void) { return mj_version(); }
int hl_header_version(void) { return mjVERSION_HEADER; }
const char *hl_last_error(void) { return hl_errmsg; }
const char *hl_last_warning(void) { return hl_warnmsg; }

mjModel *hl_load_xml(const char *path, char *err, int errsz) {
  jmp_buf env;
  jmp_buf *prev = hl_jmp;
  mjModel *m = NULL;
  if (setjmp(env) == 0) {
    hl_jmp = &env;
    m = mj_loadXML(path, NULL, err, errsz);
  } else {
    snprintf(err, errsz, "%s", hl_errmsg);
    m = NULL;
  }
  hl_jmp = prev;
  return m;
}

mjData *hl_make_data(const mjModel *m) {
  jmp_buf env;
  jmp_buf *prev = hl_jmp;
  mjData *d = NULL;
  if (setjmp(env) == 0) {
    hl_jmp = &env;
    d = mj_makeData(m);
  } else {
    d = NULL;
  }
  hl_jmp = prev;
  return d;
}

void hl_delete_model(mjModel *m) { mj_deleteModel(m); }
void hl_delete_data(mjData *d) { mj_deleteData(d); }

enum { HL_STEP = 0, HL_FORWARD = 1, HL_RNE_POST = 2, HL_RESET = 3, HL_KINEMATICS = 4 };

/* Runs one MuJoCo entry point (op) n times under the error guard.
 * Returns 0 on success, 1 if MuJoCo raised an error (text: hl_last_error). */
int hl_call(int op, const mjModel *m, mjData *d, int n) {
  jmp_buf env;
  jmp_buf *prev = hl_jmp;
  volatile int rc = 0;
  if (setjmp(env) == 0) {
    hl_jmp = &env;
    for (int i = 0; i < n; i++) {
      switch (op) {
        case HL_STEP: mj_step(m, d); break;
        case HL_FORWARD: mj_forward(m, d); break;
        case HL_RNE_POST: mj_rnePostConstraint(m, d); break;
        case HL_RESET: mj_resetData(m, d); break;
        case HL_KINEMATICS: mj_kinematics(m, d); break;
        default: break;
      }
    }
  } else {
    rc = 1;
  }
  hl_jmp = prev;
  return rc;
}

/* kind: 0 body, 1 joint, 2 camera, 3 site, 4 geom, 5 actuator */
int hl_name2id(const mjModel *m, int kind, const char *name) {
  static const int types[] = {mjOBJ_BODY, mjOBJ_JOINT, mjOBJ_CAMERA, mjOBJ_SITE, mjOBJ_GEOM, mjOBJ_ACTUATOR};
  if (kind < 0 || kind > 5) return -1;
  return mj_name2id(m, types[kind], name);
}

/* Name of object id of kind (as hl_name2id), or "" when it has none. */
const char *hl_id2name(const mjModel *m, int kind, int id) {
  static const int types[] = {mjOBJ_BODY, mjOBJ_JOINT, mjOBJ_CAMERA, mjOBJ_SITE, mjOBJ_GEOM, mjOBJ_ACTUATOR};
  if (kind < 0 || kind > 5) return "";
  const char *n = mj_id2name(m, types[kind], id);
  return n ? n : "";
}

/* sizes */
int hl_nq(const mjModel *m) { return m->nq; }
int hl_nv(const mjModel *m) { return m->nv; }
int hl_nu(const mjModel *m) { return m->nu; }
int hl_nbody(const mjModel *m) { return m->nbody; }
int hl_nmocap(const mjModel *m) { return m->nmocap; }
int hl_neq(const mjModel *m) { return m->neq; }
int hl_ncam(const mjModel *m) { return m->ncam; }
int hl_njnt(const mjModel *m) { return m->njnt; }
double hl_timestep(const mjModel *m) { return m->opt.timestep; }
int hl_nwarning(void) { return mjNWARNING; }
int hl_eq_is_weld(const mjModel *m, int i) { return m->eq_type[i] == mjEQ_WELD; }
int hl_body_mocapid(const mjModel *m, int b) { return m->body_mocapid[b]; }
int hl_jnt_qposadr(const mjModel *m, int j) { return m->jnt_qposadr[j]; }
int hl_jnt_dofadr(const mjModel *m, int j) { return m->jnt_dofadr[j]; }
mjtNum *hl_eq_data(mjModel *m) { return m->eq_data; }
int hl_neqdata(void) { return mjNEQDATA; }
int hl_nsite(const mjModel *m) { return m->nsite; }
int hl_ngeom(const mjModel *m) { return m->ngeom; }
int hl_na(const mjModel *m) { return m->na; }
const mjtNum *hl_actuator_ctrlrange(const mjModel *m) { return m->actuator_ctrlrange; }
int hl_actuator_ctrllimited(const mjModel *m, int i) { return m->actuator_ctrllimited[i]; }
int hl_site_bodyid(const mjModel *m, int s) { return m->site_bodyid[s]; }

/* mjData arrays */
mjtNum *hl_qpos(mjData *d) { return d->qpos; }
mjtNum *hl_qvel(mjData *d) { return d->qvel; }
mjtNum *hl_ctrl(mjData *d) { return d->ctrl; }
mjtNum *hl_mocap_pos(mjData *d) { return d->mocap_pos; }
mjtNum *hl_mocap_quat(mjData *d) { return d->mocap_quat; }
mjtNum *hl_xpos(mjData *d) { return d->xpos; }
mjtNum *hl_xquat(mjData *d) { return d->xquat; }
double hl_time(const mjData *d) { return d->time; }
void hl_set_time(mjData *d, double t) { d->time = t; }
mjtNum *hl_xmat(mjData *d) { return d->xmat; }
mjtNum *hl_site_xpos(mjData *d) { return d->site_xpos; }
mjtNum *hl_site_xmat(mjData *d) { return d->site_xmat; }
mjtNum *hl_geom_xpos(mjData *d) { return d->geom_xpos; }
mjtNum *hl_act(mjData *d) { return d->act; }
mjtNum *hl_actuator_force(mjData *d) { return d->actuator_force; }
mjtNum *hl_qacc_warmstart(mjData *d) { return d->qacc_warmstart; }
/* Site Jacobians (3 x nv each, row-major); needs kinematics and mj_comPos (mj_forward does both). */
void hl_jac_site(const mjModel *m, const mjData *d, mjtNum *jacp, mjtNum *jacr, int site) {
  mj_jacSite(m, d, jacp, jacr, site);
}
/* Copies the whole mjData (state, controls, warm start, derived quantities) of the same model. */
void hl_copy_data(mjData *dst, const mjModel *m, const mjData *src) { mj_copyData(dst, m, src); }
/* mpc: model switches for the planner's tasks (before the model is shared). */
void hl_disable_sensors(mjModel *m) { m->opt.disableflags |= mjDSBL_SENSOR; }
void hl_geom_disable_contacts(mjModel *m, int g) { m->geom_contype[g] = 0; m->geom_conaffinity[g] = 0; }
/* mpc: what mj_step reads of an mjData (time, state, inputs, the solver's warm start), without the
 * njmax-sized constraint arrays mj_copyData also copies (2+ MB at njmax 500, a planner's hot path). */
void hl_copy_state(mjData *dst, const mjModel *m, const mjData *src) {
  dst->time = src->time;
  mju_copy(dst->qpos, src->qpos, m->nq);
  mju_copy(dst->qvel, src->qvel, m->nv);
  mju_copy(dst->act, src->act, m->na);
  mju_copy(dst->ctrl, src->ctrl, m->nu);
  mju_copy(dst->qacc_warmstart, src->qacc_warmstart, m->nv);
  mju_copy(dst->qfrc_applied, src->qfrc_applied, m->nv);
  mju_copy(dst->xfrc_applied, src->xfrc_applied, 6 * m->nbody);
  mju_copy(dst->mocap_pos, src->mocap_pos, 3 * m->nmocap);
  mju_copy(dst->mocap_quat, src->mocap_quat, 4 * m->nmocap);
  mju_copy(dst->userdata, src->userdata, m->nuserdata);
}
int hl_warning_number(const mjData *d, int i) { return d->warning[i].number; }
void hl_warning_clear(mjData *d, int i) { d->warning[i].number = 0; d->warning[i].lastinfo = 0; }

/* ---------------------------------------------------------------- render */

typedef struct {
  OSMesaContext ctx;
  unsigned char *glbuf;
  int w, h;
  mjvScene scn;
  mjvCamera cam;
  mjvOption opt;
  mjvPerturb pert;
  mjrContext con;
} hl_renderer;

/* The context reads offscreen size and multisampling from the model; work on a
 * private copy so the shared (read-only) model is untouched. 0 on success. */
static int hl_renderer_setup(hl_renderer *r, const mjModel *m, int shadows, int multisample) {
  jmp_buf env;
  jmp_buf *prev = hl_jmp;
  mjModel *volatile mc = NULL;
  volatile int rc = 0;
  if (setjmp(env) == 0) {
    hl_jmp = &env;
    mc = mj_copyModel(NULL, m);
    if (mc->vis.global.offwidth < r->w) mc->vis.global.offwidth = r->w;
    if (mc->vis.global.offheight < r->h) mc->vis.global.offheight = r->h;
    mc->vis.quality.offsamples = multisample ? (m->vis.quality.offsamples > 0 ? m->vis.quality.offsamples : 4) : 0;
    mjv_defaultCamera(&r->cam);
    mjv_defaultOption(&r->opt);
    mjv_defaultPerturb(&r->pert);
    mjv_defaultScene(&r->scn);
    mjr_defaultContext(&r->con);
    mjv_makeScene(mc, &r->scn, 2000);
    mjr_makeContext(mc, &r->con, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &r->con);
    r->scn.flags[mjRND_SHADOW] = shadows ? 1 : 0;
  } else {
    rc = 1;
  }
  hl_jmp = prev;
  if (mc) mj_deleteModel(mc);
  return rc;
}

/* Creates an OSMesa context (RGBA, 24 depth, 8 stencil) current on this
 * thread and a MuJoCo offscreen render context for m. Returns NULL and fills
 * err on failure. shadows/multisample: 0 or 1. */
hl_renderer *hl_renderer_new(const mjModel *m, int w, int h, int shadows, int multisample,
                             char *err, int errsz) {
  hl_renderer *r = calloc(1, sizeof *r);
  if (!r) { snprintf(err, errsz, "out of memory"); return NULL; }
  r->w = w; r->h = h;
  r->ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, NULL);
  if (!r->ctx) { snprintf(err, errsz, "OSMesaCreateContextExt failed"); free(r); return NULL; }
  r->glbuf = malloc((size_t)w * h * 4);
  if (!r->glbuf || !OSMesaMakeCurrent(r->ctx, r->glbuf, GL_UNSIGNED_BYTE, w, h)) {
    snprintf(err, errsz, "OSMesaMakeCurrent failed (%dx%d)", w, h);
    OSMesaDestroyContext(r->ctx); free(r->glbuf); free(r); return NULL;
  }
  if (hl_renderer_setup(r, m, shadows, multisample) != 0) {
    snprintf(err, errsz, "%s", hl_errmsg);
    OSMesaDestroyContext(r->ctx); free(r->glbuf); free(r);
    return NULL;
  }
  if (r->con.currentBuffer != mjFB_OFFSCREEN) {
    snprintf(err, errsz, "MuJoCo offscreen framebuffer not available");
    mjr_freeContext(&r->con); mjv_freeScene(&r->scn);
    OSMesaDestroyContext(r->ctx); free(r->glbuf); free(r);
    return NULL;
  }
  return r;
}

void hl_renderer_free_camera(hl_renderer *r, double az, double el, double dist,
                             double lx, double ly, double lz) {
  r->cam.type = mjCAMERA_FREE;
  r->cam.azimuth = az; r->cam.elevation = el; r->cam.distance = dist;
  r->cam.lookat[0] = lx; r->cam.lookat[1] = ly; r->cam.lookat[2] = lz;
}

void hl_renderer_fixed_camera(hl_renderer *r, int camid) {
  r->cam.type = mjCAMERA_FIXED;
  r->cam.fixedcamid = camid;
}

/* Renders d into rgb (w*h*3 bytes, bottom row first as OpenGL gives it).
 * Returns 0 on success, 1 on a MuJoCo error. */
int hl_renderer_render(hl_renderer *r, const mjModel *m, mjData *d, unsigned char *rgb) {
  if (!OSMesaMakeCurrent(r->ctx, r->glbuf, GL_UNSIGNED_BYTE, r->w, r->h)) {
    snprintf(hl_errmsg, sizeof hl_errmsg, "OSMesaMakeCurrent failed");
    return 1;
  }
  jmp_buf env;
  jmp_buf *prev = hl_jmp;
  volatile int rc = 0;
  if (setjmp(env) == 0) {
    hl_jmp = &env;
    mjrRect vp = {0, 0, r->w, r->h};
    mjv_updateScene(m, d, &r->opt, &r->pert, &r->cam, mjCAT_ALL, &r->scn);
    mjr_render(vp, &r->scn, &r->con);
    mjr_readPixels(rgb, NULL, vp, &r->con);
  } else {
    rc = 1;
  }
  hl_jmp = prev;
  return rc;
}

void hl_renderer_delete(hl_renderer *r) {
  if (!r) return;
  OSMesaMakeCurrent(r->ctx, r->glbuf, GL_UNSIGNED_BYTE, r->w, r->h);
  mjr_freeContext(&r->con);
  mjv_freeScene(&r->scn);
  OSMesaDestroyContext(r->ctx);
  free(r->glbuf);
  free(r);
}
