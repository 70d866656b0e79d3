//! Headless offscreen rendering with OSMesa (software GL, llvmpipe).
//!
//! A [`Renderer`] owns an OSMesa context and MuJoCo's `mjrContext` for one
//! model. OSMesa contexts are current per thread: the renderer makes its
//! context current on the calling thread before each frame, so it may move
//! between threads (`Send`) but must not be used from two threads at once
//! (not `Sync`). Create one renderer per rendering thread.

use super::{ffi, Data, Model, SimError};
use serde::{Deserialize, Serialize};
use std::ffi::CStr;
use std::os::raw::c_int;

/// Rendering settings; flat so each is one `key=value` override.
/// Shadows and multisampling are off by default: with the model's own
/// settings (4096 shadow map, 4× MSAA) a 480×480 frame costs ~5× more on
/// llvmpipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// "free" (MuJoCo free camera set by the four fields below) or the name
    /// of a camera in the model (hammer scene: corner, corner2, corner3,
    /// topview, behindGripper, gripperPOV, ...).
    pub camera: String,
    /// Free camera azimuth, degrees.
    pub azimuth: f64,
    /// Free camera elevation, degrees.
    pub elevation: f64,
    /// Free camera distance to `lookat`, metres.
    pub distance: f64,
    /// Free camera target point.
    pub lookat: [f64; 3],
    /// Shadow mapping (`mjRND_SHADOW`).
    pub shadows: bool,
    /// Multisample anti-aliasing (model `vis.quality.offsamples`, 0 when off).
    pub multisample: bool,
}

/// Value of [`RenderConfig::camera`] selecting the free camera.
pub const FREE_CAMERA: &str = "free";

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            width: 480,
            height: 480,
            camera: FREE_CAMERA.to_string(),
            azimuth: 15.0,
            elevation: -22.5,
            distance: 0.75,
            lookat: [-0.15, 0.60, 0.25],
            shadows: false,
            multisample: false,
        }
    }
}

/// An RGB frame, top row first, `width * height * 3` bytes.
#[derive(Debug, Clone)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

pub struct Renderer {
    ptr: *mut ffi::HlRenderer,
    width: usize,
    height: usize,
    scratch: Vec<u8>,
}

// SAFETY: the renderer's state is heap memory owned by this value; its GL
// context is made current on whichever thread calls `render`, and `&mut self`
// there prevents concurrent use.
unsafe impl Send for Renderer {}

impl Renderer {
    pub fn new(model: &Model, cfg: &RenderConfig) -> Result<Renderer, SimError> {
        if cfg.width == 0 || cfg.height == 0 || cfg.width > 8192 || cfg.height > 8192 {
            return Err(SimError::Other(format!("bad render size {}x{}", cfg.width, cfg.height)));
        }
        let camid = if cfg.camera == FREE_CAMERA { None } else { Some(model.camera_id(&cfg.camera)?) };
        let mut err = vec![0u8; 1024];
        let ptr = unsafe {
            ffi::hl_renderer_new(
                model.raw(),
                cfg.width as c_int,
                cfg.height as c_int,
                cfg.shadows as c_int,
                cfg.multisample as c_int,
                err.as_mut_ptr().cast(),
                err.len() as c_int,
            )
        };
        if ptr.is_null() {
            let msg = CStr::from_bytes_until_nul(&err).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            return Err(SimError::Other(format!("could not create the OSMesa renderer: {msg}")));
        }
        match camid {
            None => unsafe {
                ffi::hl_renderer_free_camera(
                    ptr,
                    cfg.azimuth,
                    cfg.elevation,
                    cfg.distance,
                    cfg.lookat[0],
                    cfg.lookat[1],
                    cfg.lookat[2],
                )
            },
            Some(id) => unsafe { ffi::hl_renderer_fixed_camera(ptr, id as c_int) },
        }
        Ok(Renderer { ptr, width: cfg.width, height: cfg.height, scratch: vec![0; cfg.width * cfg.height * 3] })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }

    /// Renders the current state of `data` (call after `forward`/`step`).
    pub fn render(&mut self, data: &mut Data) -> Result<Frame, SimError> {
        let mut frame = Frame { width: self.width, height: self.height, rgb: vec![0; self.width * self.height * 3] };
        self.render_into(data, &mut frame.rgb)?;
        Ok(frame)
    }

    /// Renders into `rgb` (`width * height * 3` bytes, top row first).
    pub fn render_into(&mut self, data: &mut Data, rgb: &mut [u8]) -> Result<(), SimError> {
        assert_eq!(rgb.len(), self.width * self.height * 3);
        let model = data.model().clone();
        let rc = unsafe { ffi::hl_renderer_render(self.ptr, model.raw(), data.raw(), self.scratch.as_mut_ptr()) };
        if rc != 0 {
            return Err(SimError::Mujoco(super::last_error()));
        }
        // OpenGL returns the bottom row first.
        let row = self.width * 3;
        for (dst, src) in rgb.chunks_exact_mut(row).zip(self.scratch.chunks_exact(row).rev()) {
            dst.copy_from_slice(src);
        }
        Ok(())
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        unsafe { ffi::hl_renderer_delete(self.ptr) }
    }
}

impl RenderConfig {
    /// Ranges of the keys, named `{prefix}.KEY` (`task.render.width`).
    pub fn validate(&self, prefix: &str) -> Result<(), crate::error::ConfigError> {
        use crate::error::within;
        within(&format!("{prefix}.width"), self.width as f64, "[1, 8192]")?;
        within(&format!("{prefix}.height"), self.height as f64, "[1, 8192]")?;
        within(&format!("{prefix}.azimuth"), self.azimuth, "(-inf, inf)")?;
        within(&format!("{prefix}.elevation"), self.elevation, "[-90, 90]")?;
        within(&format!("{prefix}.distance"), self.distance, "(0, inf)")?;
        for (i, v) in self.lookat.iter().enumerate() {
            within(&format!("{prefix}.lookat[{i}]"), *v, "(-inf, inf)")?;
        }
        Ok(())
    }
}
