//! MuJoCo 2.2.2 behind a small safe layer: [`Model`], [`Data`], errors carrying
//! MuJoCo's own message, warning counters, and the OSMesa renderer
//! ([`render`]) plus an ffmpeg video writer ([`video`]).
//!
//! All calls go through a C shim (`src/sim/shim.c`) compiled against the
//! installed headers, so no struct layout is hand-written in Rust. MuJoCo
//! errors (`mju_user_error`) are caught by the shim and returned as
//! [`SimError::Mujoco`] instead of exiting the process.

pub mod ffi;
pub mod physics;
pub mod render;
pub mod video;

use std::ffi::{CStr, CString};
use std::os::raw::c_int;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// The MuJoCo version (`mj_version()`) hammerlab is written and tested against.
pub const MUJOCO_VERSION: i32 = 222;

/// Default scene path, relative to the repository root.
pub const DEFAULT_SCENE: &str = "assets/metaworld/sawyer_xyz/sawyer_hammer.xml";

/// Names of MuJoCo 2.2.2's `mjtWarning` values, in index order.
pub const WARNING_NAMES: [&str; 8] =
    ["inertia", "contactfull", "cnstrfull", "vgeomfull", "badqpos", "badqvel", "badqacc", "badctrl"];

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("MuJoCo could not load {path}: {msg}")]
    Load { path: PathBuf, msg: String },
    #[error("MuJoCo error: {0}")]
    Mujoco(String),
    #[error("MuJoCo version mismatch: library reports {found}, hammerlab needs {MUJOCO_VERSION} (2.2.2, Debian 12's libmujoco2.2.2)")]
    Version { found: i32 },
    #[error("no {kind} named {name:?} in the model")]
    Name { kind: &'static str, name: String },
    #[error("mjData is in an undefined state after an earlier MuJoCo error; reset it first")]
    Poisoned,
    #[error("{0}")]
    Other(String),
}

/// Resolves a scene path: as given if it exists (absolute, or relative to the
/// current directory), else relative to this crate's source directory.
pub fn resolve_path(p: &Path) -> PathBuf {
    if p.is_absolute() || p.exists() {
        return p.to_path_buf();
    }
    let alt = Path::new(env!("CARGO_MANIFEST_DIR")).join(p);
    if alt.exists() {
        alt
    } else {
        p.to_path_buf()
    }
}

/// The hammer scene ([`DEFAULT_SCENE`]) resolved with [`resolve_path`].
pub fn asset_path() -> PathBuf {
    resolve_path(Path::new(DEFAULT_SCENE))
}

fn init_once() -> Result<(), SimError> {
    static INIT: OnceLock<i32> = OnceLock::new();
    let v = *INIT.get_or_init(|| unsafe {
        ffi::hl_install_handlers();
        ffi::hl_version()
    });
    if v != MUJOCO_VERSION {
        return Err(SimError::Version { found: v });
    }
    Ok(())
}

fn last_error() -> String {
    unsafe { CStr::from_ptr(ffi::hl_last_error()) }.to_string_lossy().into_owned()
}

/// A compiled MuJoCo model (`mjModel`).
pub struct Model {
    ptr: *mut ffi::MjModel,
}

// SAFETY: an mjModel is plain heap memory owned by this value. After loading,
// hammerlab only reads it (`&self` methods never write, the only writer takes
// `&mut self`), and MuJoCo's step/forward/render functions take it as
// `const mjModel*`, so sharing it between threads is sound.
unsafe impl Send for Model {}
unsafe impl Sync for Model {}

impl Model {
    /// Loads an MJCF file. The error carries MuJoCo's own parser message.
    pub fn from_xml(path: impl AsRef<Path>) -> Result<Model, SimError> {
        init_once()?;
        let path = path.as_ref();
        let c = CString::new(path.as_os_str().as_encoded_bytes())
            .map_err(|_| SimError::Other(format!("path contains a NUL byte: {}", path.display())))?;
        let mut err = vec![0u8; 1024];
        // MuJoCo's XML parser keeps global state; one load at a time.
        static LOAD: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let ptr = {
            let _guard = LOAD.lock().unwrap_or_else(|e| e.into_inner());
            unsafe { ffi::hl_load_xml(c.as_ptr(), err.as_mut_ptr().cast(), err.len() as c_int) }
        };
        if ptr.is_null() {
            let msg = CStr::from_bytes_until_nul(&err).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let msg = if msg.is_empty() { "unknown error".to_string() } else { msg };
            return Err(SimError::Load { path: path.to_path_buf(), msg });
        }
        Ok(Model { ptr })
    }

    pub(crate) fn raw(&self) -> *const ffi::MjModel {
        self.ptr
    }

    pub fn nq(&self) -> usize {
        unsafe { ffi::hl_nq(self.ptr) as usize }
    }
    pub fn nv(&self) -> usize {
        unsafe { ffi::hl_nv(self.ptr) as usize }
    }
    pub fn nu(&self) -> usize {
        unsafe { ffi::hl_nu(self.ptr) as usize }
    }
    pub fn nbody(&self) -> usize {
        unsafe { ffi::hl_nbody(self.ptr) as usize }
    }
    pub fn nmocap(&self) -> usize {
        unsafe { ffi::hl_nmocap(self.ptr) as usize }
    }
    pub fn neq(&self) -> usize {
        unsafe { ffi::hl_neq(self.ptr) as usize }
    }
    pub fn ncam(&self) -> usize {
        unsafe { ffi::hl_ncam(self.ptr) as usize }
    }
    pub fn njnt(&self) -> usize {
        unsafe { ffi::hl_njnt(self.ptr) as usize }
    }
    /// `opt.timestep` in seconds.
    pub fn timestep(&self) -> f64 {
        unsafe { ffi::hl_timestep(self.ptr) }
    }

    fn lookup(&self, kind: c_int, what: &'static str, name: &str) -> Result<usize, SimError> {
        let c = CString::new(name).map_err(|_| SimError::Name { kind: what, name: name.into() })?;
        let id = unsafe { ffi::hl_name2id(self.ptr, kind, c.as_ptr()) };
        if id < 0 {
            Err(SimError::Name { kind: what, name: name.into() })
        } else {
            Ok(id as usize)
        }
    }
    /// The names of the model's cameras, in id order (unnamed ones as `#id`).
    pub fn camera_names(&self) -> Vec<String> {
        (0..self.ncam())
            .map(|i| {
                let n = unsafe { CStr::from_ptr(ffi::hl_id2name(self.ptr, ffi::KIND_CAMERA, i as c_int)) };
                let n = n.to_string_lossy();
                if n.is_empty() {
                    format!("#{i}")
                } else {
                    n.into_owned()
                }
            })
            .collect()
    }
    pub fn body_id(&self, name: &str) -> Result<usize, SimError> {
        self.lookup(ffi::KIND_BODY, "body", name)
    }
    pub fn joint_id(&self, name: &str) -> Result<usize, SimError> {
        self.lookup(ffi::KIND_JOINT, "joint", name)
    }
    pub fn camera_id(&self, name: &str) -> Result<usize, SimError> {
        self.lookup(ffi::KIND_CAMERA, "camera", name)
    }
    pub fn site_id(&self, name: &str) -> Result<usize, SimError> {
        self.lookup(ffi::KIND_SITE, "site", name)
    }
    pub fn geom_id(&self, name: &str) -> Result<usize, SimError> {
        self.lookup(ffi::KIND_GEOM, "geom", name)
    }
    pub fn actuator_id(&self, name: &str) -> Result<usize, SimError> {
        self.lookup(ffi::KIND_ACTUATOR, "actuator", name)
    }
    pub fn nsite(&self) -> usize {
        unsafe { ffi::hl_nsite(self.ptr) as usize }
    }
    pub fn ngeom(&self) -> usize {
        unsafe { ffi::hl_ngeom(self.ptr) as usize }
    }
    /// Number of actuator activations (`na`).
    pub fn na(&self) -> usize {
        unsafe { ffi::hl_na(self.ptr) as usize }
    }
    /// `actuator_ctrlrange` of actuator i as (lo, hi), or None when the actuator is not ctrllimited.
    pub fn ctrlrange(&self, i: usize) -> Option<(f64, f64)> {
        assert!(i < self.nu());
        unsafe {
            if ffi::hl_actuator_ctrllimited(self.ptr, i as c_int) == 0 {
                return None;
            }
            let r = ffi::hl_actuator_ctrlrange(self.ptr);
            Some((*r.add(2 * i), *r.add(2 * i + 1)))
        }
    }
    /// The body a site is attached to.
    pub fn site_bodyid(&self, site: usize) -> usize {
        assert!(site < self.nsite());
        unsafe { ffi::hl_site_bodyid(self.ptr, site as c_int) as usize }
    }

    // mpc: model switches for the planner's tasks (only before the model is shared).
    /// Turn off all sensors (`mjDSBL_SENSOR`): a task that reads none skips their cost.
    pub fn disable_sensors(&mut self) {
        unsafe { ffi::hl_disable_sensors(self.ptr) }
    }
    /// Take a geom out of collisions (`contype = conaffinity = 0`).
    pub fn geom_disable_contacts(&mut self, geom: usize) {
        assert!(geom < self.ngeom());
        unsafe { ffi::hl_geom_disable_contacts(self.ptr, geom as c_int) }
    }

    /// Index into `mocap_pos`/`mocap_quat` of a mocap body, or None.
    pub fn body_mocapid(&self, body: usize) -> Option<usize> {
        assert!(body < self.nbody());
        let id = unsafe { ffi::hl_body_mocapid(self.ptr, body as c_int) };
        (id >= 0).then_some(id as usize)
    }
    /// Start of a joint's coordinates in `qpos`.
    pub fn jnt_qposadr(&self, joint: usize) -> usize {
        assert!(joint < self.njnt());
        unsafe { ffi::hl_jnt_qposadr(self.ptr, joint as c_int) as usize }
    }
    /// Start of a joint's degrees of freedom in `qvel`.
    pub fn jnt_dofadr(&self, joint: usize) -> usize {
        assert!(joint < self.njnt());
        unsafe { ffi::hl_jnt_dofadr(self.ptr, joint as c_int) as usize }
    }
    pub fn eq_is_weld(&self, i: usize) -> bool {
        assert!(i < self.neq());
        unsafe { ffi::hl_eq_is_weld(self.ptr, i as c_int) != 0 }
    }
    /// `eq_data` of constraint i (mjNEQDATA = 11 values in 2.2.2).
    pub fn eq_data(&self, i: usize) -> &[f64] {
        assert!(i < self.neq());
        let n = unsafe { ffi::hl_neqdata() } as usize;
        unsafe { std::slice::from_raw_parts(ffi::hl_eq_data(self.ptr).add(i * n), n) }
    }
    /// Mutable `eq_data` of constraint i; only before the model is shared.
    pub fn eq_data_mut(&mut self, i: usize) -> &mut [f64] {
        assert!(i < self.neq());
        let n = unsafe { ffi::hl_neqdata() } as usize;
        unsafe { std::slice::from_raw_parts_mut(ffi::hl_eq_data(self.ptr).add(i * n), n) }
    }
}

impl Drop for Model {
    fn drop(&mut self) {
        unsafe { ffi::hl_delete_model(self.ptr) }
    }
}

/// A MuJoCo warning counter that fired (`mjData.warning[i].number > 0`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Warning {
    pub name: &'static str,
    pub count: i32,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ×{}", self.name, self.count)
    }
}

/// Simulation state (`mjData`) for one [`Model`]; keeps the model alive.
pub struct Data {
    ptr: *mut ffi::MjData,
    model: Arc<Model>,
    poisoned: bool,
}

// SAFETY: mjData is heap memory owned exclusively by this value, and the model
// it refers to is Send + Sync. Nothing in it is tied to a thread.
unsafe impl Send for Data {}

impl Data {
    pub fn new(model: &Arc<Model>) -> Result<Data, SimError> {
        let ptr = unsafe { ffi::hl_make_data(model.raw()) };
        if ptr.is_null() {
            return Err(SimError::Mujoco(last_error()));
        }
        Ok(Data { ptr, model: model.clone(), poisoned: false })
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    pub(crate) fn raw(&mut self) -> *mut ffi::MjData {
        self.ptr
    }

    fn call(&mut self, op: c_int, n: usize) -> Result<(), SimError> {
        if self.poisoned {
            return Err(SimError::Poisoned);
        }
        let rc = unsafe { ffi::hl_call(op, self.model.raw(), self.ptr, n as c_int) };
        if rc != 0 {
            self.poisoned = true;
            return Err(SimError::Mujoco(last_error()));
        }
        Ok(())
    }

    /// `mj_step` once.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.call(ffi::HL_STEP, 1)
    }
    /// `mj_step` n times (one FFI crossing).
    pub fn step_n(&mut self, n: usize) -> Result<(), SimError> {
        self.call(ffi::HL_STEP, n)
    }
    pub fn forward(&mut self) -> Result<(), SimError> {
        self.call(ffi::HL_FORWARD, 1)
    }
    pub fn rne_post_constraint(&mut self) -> Result<(), SimError> {
        self.call(ffi::HL_RNE_POST, 1)
    }
    /// `mj_kinematics`: body/geom/site poses (`xpos`, `xquat`, ...) from `qpos` and mocap.
    pub fn kinematics(&mut self) -> Result<(), SimError> {
        self.call(ffi::HL_KINEMATICS, 1)
    }
    /// `mj_resetData`; also clears the poisoned flag and the warning counters.
    pub fn reset(&mut self) -> Result<(), SimError> {
        self.poisoned = false;
        self.call(ffi::HL_RESET, 1)
    }

    /// Simulation time in seconds.
    pub fn time(&self) -> f64 {
        unsafe { ffi::hl_time(self.ptr) }
    }

    pub fn set_time(&mut self, t: f64) {
        unsafe { ffi::hl_set_time(self.ptr, t) }
    }

    /// Copies all of `src` (same model) into this one: state, controls, warm
    /// start and derived quantities (`mj_copyData`). Clears the poisoned flag.
    pub fn copy_from(&mut self, src: &Data) {
        assert!(Arc::ptr_eq(&self.model, &src.model), "copy_from needs Data of the same Model");
        unsafe { ffi::hl_copy_data(self.ptr, self.model.raw(), src.ptr) };
        self.poisoned = src.poisoned;
    }

    // mpc: a planner's rollout start.
    /// Copies what `mj_step` reads from `src` (same model): time, qpos, qvel,
    /// act, ctrl, the warm start, applied forces, mocap poses, userdata; not
    /// the derived quantities (the next step recomputes them) nor the
    /// constraint arrays `copy_from` copies. Clears the poisoned flag and the warnings.
    pub fn copy_state_from(&mut self, src: &Data) {
        assert!(Arc::ptr_eq(&self.model, &src.model), "copy_state_from needs Data of the same Model");
        unsafe { ffi::hl_copy_state(self.ptr, self.model.raw(), src.ptr) };
        self.poisoned = src.poisoned;
        self.clear_warnings();
    }

    fn slice(&self, p: *mut f64, n: usize) -> &[f64] {
        unsafe { std::slice::from_raw_parts(p, n) }
    }
    fn slice_mut(&mut self, p: *mut f64, n: usize) -> &mut [f64] {
        unsafe { std::slice::from_raw_parts_mut(p, n) }
    }
    pub fn qpos(&self) -> &[f64] {
        self.slice(unsafe { ffi::hl_qpos(self.ptr) }, self.model.nq())
    }
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        let n = self.model.nq();
        self.slice_mut(unsafe { ffi::hl_qpos(self.ptr) }, n)
    }
    pub fn qvel(&self) -> &[f64] {
        self.slice(unsafe { ffi::hl_qvel(self.ptr) }, self.model.nv())
    }
    pub fn qvel_mut(&mut self) -> &mut [f64] {
        let n = self.model.nv();
        self.slice_mut(unsafe { ffi::hl_qvel(self.ptr) }, n)
    }
    pub fn ctrl(&self) -> &[f64] {
        self.slice(unsafe { ffi::hl_ctrl(self.ptr) }, self.model.nu())
    }
    pub fn ctrl_mut(&mut self) -> &mut [f64] {
        let n = self.model.nu();
        self.slice_mut(unsafe { ffi::hl_ctrl(self.ptr) }, n)
    }
    pub fn mocap_pos(&self, mocap: usize) -> [f64; 3] {
        assert!(mocap < self.model.nmocap());
        let s = self.slice(unsafe { ffi::hl_mocap_pos(self.ptr) }, 3 * self.model.nmocap());
        [s[3 * mocap], s[3 * mocap + 1], s[3 * mocap + 2]]
    }
    pub fn set_mocap_pos(&mut self, mocap: usize, pos: [f64; 3]) {
        let n = self.model.nmocap();
        assert!(mocap < n);
        let s = self.slice_mut(unsafe { ffi::hl_mocap_pos(self.ptr) }, 3 * n);
        s[3 * mocap..3 * mocap + 3].copy_from_slice(&pos);
    }
    pub fn set_mocap_quat(&mut self, mocap: usize, quat: [f64; 4]) {
        let n = self.model.nmocap();
        assert!(mocap < n);
        let s = self.slice_mut(unsafe { ffi::hl_mocap_quat(self.ptr) }, 4 * n);
        s[4 * mocap..4 * mocap + 4].copy_from_slice(&quat);
    }
    /// World position of a body's frame (`xpos`).
    pub fn xpos(&self, body: usize) -> [f64; 3] {
        let s = self.slice(unsafe { ffi::hl_xpos(self.ptr) }, 3 * self.model.nbody());
        [s[3 * body], s[3 * body + 1], s[3 * body + 2]]
    }
    /// World orientation of a body's frame (`xquat`, w x y z).
    pub fn xquat(&self, body: usize) -> [f64; 4] {
        let s = self.slice(unsafe { ffi::hl_xquat(self.ptr) }, 4 * self.model.nbody());
        [s[4 * body], s[4 * body + 1], s[4 * body + 2], s[4 * body + 3]]
    }

    /// World rotation matrix of a body (`xmat`, row-major 3×3).
    pub fn xmat(&self, body: usize) -> [f64; 9] {
        let s = self.slice(unsafe { ffi::hl_xmat(self.ptr) }, 9 * self.model.nbody());
        s[9 * body..9 * body + 9].try_into().unwrap()
    }
    /// World position of a site (`site_xpos`).
    pub fn site_xpos(&self, site: usize) -> [f64; 3] {
        let s = self.slice(unsafe { ffi::hl_site_xpos(self.ptr) }, 3 * self.model.nsite());
        [s[3 * site], s[3 * site + 1], s[3 * site + 2]]
    }
    /// Overwrites a site's derived world position until the next kinematics pass
    /// (Fetch draws its goal this way before rendering a frame).
    pub fn set_site_xpos(&mut self, site: usize, pos: [f64; 3]) {
        let n = self.model.nsite();
        assert!(site < n);
        let s = self.slice_mut(unsafe { ffi::hl_site_xpos(self.ptr) }, 3 * n);
        s[3 * site..3 * site + 3].copy_from_slice(&pos);
    }
    /// World rotation matrix of a site (`site_xmat`, row-major 3×3).
    pub fn site_xmat(&self, site: usize) -> [f64; 9] {
        let s = self.slice(unsafe { ffi::hl_site_xmat(self.ptr) }, 9 * self.model.nsite());
        s[9 * site..9 * site + 9].try_into().unwrap()
    }
    /// World position of a geom (`geom_xpos`).
    pub fn geom_xpos(&self, geom: usize) -> [f64; 3] {
        let s = self.slice(unsafe { ffi::hl_geom_xpos(self.ptr) }, 3 * self.model.ngeom());
        [s[3 * geom], s[3 * geom + 1], s[3 * geom + 2]]
    }
    /// Actuator activations (`act`, length `na`).
    pub fn act(&self) -> &[f64] {
        self.slice(unsafe { ffi::hl_act(self.ptr) }, self.model.na())
    }
    pub fn act_mut(&mut self) -> &mut [f64] {
        let n = self.model.na();
        self.slice_mut(unsafe { ffi::hl_act(self.ptr) }, n)
    }
    /// Actuator forces of the last forward pass (`actuator_force`, length `nu`).
    pub fn actuator_force(&self) -> &[f64] {
        self.slice(unsafe { ffi::hl_actuator_force(self.ptr) }, self.model.nu())
    }
    /// The constraint solver's warm start (`qacc_warmstart`, length `nv`).
    pub fn qacc_warmstart(&self) -> &[f64] {
        self.slice(unsafe { ffi::hl_qacc_warmstart(self.ptr) }, self.model.nv())
    }
    pub fn qacc_warmstart_mut(&mut self) -> &mut [f64] {
        let n = self.model.nv();
        self.slice_mut(unsafe { ffi::hl_qacc_warmstart(self.ptr) }, n)
    }
    /// Translational and rotational Jacobians of a site (each 3 × nv, row-major;
    /// `mj_jacSite`). Valid after `forward` (or kinematics + comPos).
    pub fn jac_site(&self, site: usize) -> (Vec<f64>, Vec<f64>) {
        assert!(site < self.model.nsite());
        let nv = self.model.nv();
        let (mut jp, mut jr) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
        unsafe { ffi::hl_jac_site(self.model.raw(), self.ptr, jp.as_mut_ptr(), jr.as_mut_ptr(), site as c_int) };
        (jp, jr)
    }

    /// Warning counters that fired since the last reset / [`Data::clear_warnings`].
    pub fn warnings(&self) -> Vec<Warning> {
        let n = unsafe { ffi::hl_nwarning() } as usize;
        (0..n.min(WARNING_NAMES.len()))
            .filter_map(|i| {
                let count = unsafe { ffi::hl_warning_number(self.ptr, i as c_int) };
                (count > 0).then_some(Warning { name: WARNING_NAMES[i], count })
            })
            .collect()
    }
    /// The text of the most recent MuJoCo warning on this thread.
    pub fn last_warning_text() -> String {
        unsafe { CStr::from_ptr(ffi::hl_last_warning()) }.to_string_lossy().into_owned()
    }
    pub fn clear_warnings(&mut self) {
        let n = unsafe { ffi::hl_nwarning() };
        for i in 0..n {
            unsafe { ffi::hl_warning_clear(self.ptr, i) }
        }
    }
}

impl Drop for Data {
    fn drop(&mut self) {
        unsafe { ffi::hl_delete_data(self.ptr) }
    }
}
