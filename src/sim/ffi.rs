//! Raw bindings to the C shim (`src/sim/shim.c`), which wraps exactly the
//! MuJoCo 2.2.2 and OSMesa API that hammerlab uses. Struct layouts never cross
//! this boundary: `mjModel`, `mjData` and the renderer are opaque.

use std::os::raw::{c_char, c_int, c_uchar};

#[repr(C)]
pub struct MjModel {
    _private: [u8; 0],
}
#[repr(C)]
pub struct MjData {
    _private: [u8; 0],
}
#[repr(C)]
pub struct HlRenderer {
    _private: [u8; 0],
}

pub const HL_STEP: c_int = 0;
pub const HL_FORWARD: c_int = 1;
pub const HL_RNE_POST: c_int = 2;
pub const HL_RESET: c_int = 3;
pub const HL_KINEMATICS: c_int = 4;

pub const KIND_BODY: c_int = 0;
pub const KIND_JOINT: c_int = 1;
pub const KIND_CAMERA: c_int = 2;
pub const KIND_SITE: c_int = 3;
pub const KIND_GEOM: c_int = 4;
pub const KIND_ACTUATOR: c_int = 5;

extern "C" {
    pub fn hl_install_handlers();
    pub fn hl_version() -> c_int;
    pub fn hl_header_version() -> c_int;
    pub fn hl_last_error() -> *const c_char;
    pub fn hl_last_warning() -> *const c_char;

    pub fn hl_load_xml(path: *const c_char, err: *mut c_char, errsz: c_int) -> *mut MjModel;
    pub fn hl_make_data(m: *const MjModel) -> *mut MjData;
    pub fn hl_delete_model(m: *mut MjModel);
    pub fn hl_delete_data(d: *mut MjData);
    pub fn hl_call(op: c_int, m: *const MjModel, d: *mut MjData, n: c_int) -> c_int;
    pub fn hl_name2id(m: *const MjModel, kind: c_int, name: *const c_char) -> c_int;
    pub fn hl_id2name(m: *const MjModel, kind: c_int, id: c_int) -> *const c_char;

    pub fn hl_nq(m: *const MjModel) -> c_int;
    pub fn hl_nv(m: *const MjModel) -> c_int;
    pub fn hl_nu(m: *const MjModel) -> c_int;
    pub fn hl_nbody(m: *const MjModel) -> c_int;
    pub fn hl_nmocap(m: *const MjModel) -> c_int;
    pub fn hl_neq(m: *const MjModel) -> c_int;
    pub fn hl_ncam(m: *const MjModel) -> c_int;
    pub fn hl_njnt(m: *const MjModel) -> c_int;
    pub fn hl_timestep(m: *const MjModel) -> f64;
    pub fn hl_nwarning() -> c_int;
    pub fn hl_eq_is_weld(m: *const MjModel, i: c_int) -> c_int;
    pub fn hl_body_mocapid(m: *const MjModel, b: c_int) -> c_int;
    pub fn hl_jnt_qposadr(m: *const MjModel, j: c_int) -> c_int;
    pub fn hl_jnt_dofadr(m: *const MjModel, j: c_int) -> c_int;
    pub fn hl_eq_data(m: *mut MjModel) -> *mut f64;
    pub fn hl_neqdata() -> c_int;
    pub fn hl_nsite(m: *const MjModel) -> c_int;
    pub fn hl_ngeom(m: *const MjModel) -> c_int;
    pub fn hl_na(m: *const MjModel) -> c_int;
    pub fn hl_actuator_ctrlrange(m: *const MjModel) -> *const f64;
    pub fn hl_actuator_ctrllimited(m: *const MjModel, i: c_int) -> c_int;
    pub fn hl_site_bodyid(m: *const MjModel, s: c_int) -> c_int;

    pub fn hl_qpos(d: *mut MjData) -> *mut f64;
    pub fn hl_qvel(d: *mut MjData) -> *mut f64;
    pub fn hl_ctrl(d: *mut MjData) -> *mut f64;
    pub fn hl_mocap_pos(d: *mut MjData) -> *mut f64;
    pub fn hl_mocap_quat(d: *mut MjData) -> *mut f64;
    pub fn hl_xpos(d: *mut MjData) -> *mut f64;
    pub fn hl_xquat(d: *mut MjData) -> *mut f64;
    pub fn hl_time(d: *const MjData) -> f64;
    pub fn hl_set_time(d: *mut MjData, t: f64);
    pub fn hl_xmat(d: *mut MjData) -> *mut f64;
    pub fn hl_site_xpos(d: *mut MjData) -> *mut f64;
    pub fn hl_site_xmat(d: *mut MjData) -> *mut f64;
    pub fn hl_geom_xpos(d: *mut MjData) -> *mut f64;
    pub fn hl_act(d: *mut MjData) -> *mut f64;
    pub fn hl_actuator_force(d: *mut MjData) -> *mut f64;
    pub fn hl_qacc_warmstart(d: *mut MjData) -> *mut f64;
    pub fn hl_jac_site(m: *const MjModel, d: *const MjData, jacp: *mut f64, jacr: *mut f64, site: c_int);
    pub fn hl_copy_data(dst: *mut MjData, m: *const MjModel, src: *const MjData);
    // mpc: model switches for the planner's tasks.
    pub fn hl_disable_sensors(m: *mut MjModel);
    pub fn hl_geom_disable_contacts(m: *mut MjModel, g: c_int);
    pub fn hl_copy_state(dst: *mut MjData, m: *const MjModel, src: *const MjData);
    pub fn hl_warning_number(d: *const MjData, i: c_int) -> c_int;
    pub fn hl_warning_clear(d: *mut MjData, i: c_int);

    pub fn hl_renderer_new(
        m: *const MjModel,
        w: c_int,
        h: c_int,
        shadows: c_int,
        multisample: c_int,
        err: *mut c_char,
        errsz: c_int,
    ) -> *mut HlRenderer;
    pub fn hl_renderer_free_camera(r: *mut HlRenderer, az: f64, el: f64, dist: f64, lx: f64, ly: f64, lz: f64);
    pub fn hl_renderer_fixed_camera(r: *mut HlRenderer, camid: c_int);
    pub fn hl_renderer_render(r: *mut HlRenderer, m: *const MjModel, d: *mut MjData, rgb: *mut c_uchar) -> c_int;
    pub fn hl_renderer_delete(r: *mut HlRenderer);
}
