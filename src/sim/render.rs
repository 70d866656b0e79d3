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

/// Where the camera looks from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Camera {
    /// MuJoCo free camera (`mjCAMERA_FREE`).
    Free {
        azimuth: f64,
        elevation: f64,
        distance: f64,
        lookat: [f64; 3],
    },
    /// A camera defined in the model, by name (e.g. "corner").
    Named(String),
}

impl Default for Camera {
    fn default() -> Self {
        Camera::Free {
            azimuth: 15.0,
            elevation: -22.5,
            distance: 0.75,
            lookat: [-0.15, 0.60, 0.25],
        }
    }
}

/// Rendering settings. Shadows and multisampling are off by default: with the
/// model's own settings (4096 shadow map, 4× MSAA) a 480×480 frame costs
/// ~5× more on llvmpipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// Free camera (default) or a named model camera.
    pub camera: Camera,
    /// Shadow mapping (`mjRND_SHADOW`).
    pub shadows: bool,
    /// Multisample anti-aliasing (model `vis.quality.offsamples`, 0 when off).
    pub multisample: bool,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            width: 480,
            height: 480,
            camera: Camera::default(),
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
            return Err(SimError::Other(format!(
                "bad render size {}x{}",
                cfg.width, cfg.height
            )));
        }
        let camid = match &cfg.camera {
            Camera::Named(name) => Some(model.camera_id(name)?),
            Camera::Free { .. } => None,
        };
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
            let msg = CStr::from_bytes_until_nul(&err)
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            return Err(SimError::Other(format!(
                "could not create the OSMesa renderer: {msg}"
            )));
        }
        match (&cfg.camera, camid) {
            (
                Camera::Free {
                    azimuth,
                    elevation,
                    distance,
                    lookat,
                },
                _,
            ) => unsafe {
                ffi::hl_renderer_free_camera(
                    ptr, *azimuth, *elevation, *distance, lookat[0], lookat[1], lookat[2],
                )
            },
            (Camera::Named(_), Some(id)) => unsafe {
                ffi::hl_renderer_fixed_camera(ptr, id as c_int)
            },
            (Camera::Named(_), None) => unreachable!(),
        }
        Ok(Renderer {
            ptr,
            width: cfg.width,
            height: cfg.height,
            scratch: vec![0; cfg.width * cfg.height * 3],
        })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }

    /// Renders the current state of `data` (call after `forward`/`step`).
    pub fn render(&mut self, data: &mut Data) -> Result<Frame, SimError> {
        let mut frame = Frame {
            width: self.width,
            height: self.height,
            rgb: vec![0; self.width * self.height * 3],
        };
        self.render_into(data, &mut frame.rgb)?;
        Ok(frame)
    }

    /// Renders into `rgb` (`width * height * 3` bytes, top row first).
    pub fn render_into(&mut self, data: &mut Data, rgb: &mut [u8]) -> Result<(), SimError> {
        assert_eq!(rgb.len(), self.width * self.height * 3);
        let model = data.model().clone();
        let rc = unsafe {
            ffi::hl_renderer_render(self.ptr, model.raw(), data.raw(), self.scratch.as_mut_ptr())
        };
        if rc != 0 {
            return Err(SimError::Mujoco(super::last_error()));
        }
        // OpenGL returns the bottom row first.
        let row = self.width * 3;
        for (dst, src) in rgb
            .chunks_exact_mut(row)
            .zip(self.scratch.chunks_exact(row).rev())
        {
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
