//! MP4 (H.264) encoding by piping raw RGB frames into Debian's `ffmpeg`.

use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

pub struct VideoWriter {
    child: Option<Child>,
    path: PathBuf,
    width: usize,
    height: usize,
    frames: usize,
}

impl VideoWriter {
    /// Starts `ffmpeg -f rawvideo -pix_fmt rgb24 -s WxH -r FPS -i - -c:v libx264
    /// -pix_fmt yuv420p PATH`. Width and height must be even (yuv420p).
    pub fn new(path: &Path, width: usize, height: usize, fps: u32) -> Result<VideoWriter> {
        if !width.is_multiple_of(2) || !height.is_multiple_of(2) {
            bail!("video size {width}x{height}: width and height must be even for yuv420p");
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let child = Command::new("ffmpeg")
            .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s"])
            .arg(format!("{width}x{height}"))
            .arg("-r")
            .arg(fps.to_string())
            .args(["-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::NotFound => {
                    anyhow::anyhow!("ffmpeg not found on PATH: run 'make deps' (apt-get install ffmpeg)")
                }
                _ => anyhow::anyhow!("could not start ffmpeg: {e}"),
            })?;
        Ok(VideoWriter { child: Some(child), path: path.to_path_buf(), width, height, frames: 0 })
    }

    /// Appends one frame (`width * height * 3` RGB bytes, top row first).
    pub fn push(&mut self, rgb: &[u8]) -> Result<()> {
        if rgb.len() != self.width * self.height * 3 {
            bail!("frame has {} bytes, expected {}x{}x3", rgb.len(), self.width, self.height);
        }
        let child = self.child.as_mut().context("video writer already finished")?;
        child.stdin.as_mut().context("ffmpeg stdin closed")?.write_all(rgb).context("writing a frame to ffmpeg")?;
        self.frames += 1;
        Ok(())
    }

    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Closes the pipe and waits for ffmpeg; fails with ffmpeg's message.
    pub fn finish(mut self) -> Result<PathBuf> {
        let mut child = self.child.take().context("video writer already finished")?;
        drop(child.stdin.take());
        let out = child.wait_with_output().context("waiting for ffmpeg")?;
        if !out.status.success() {
            bail!("ffmpeg failed writing {}: {}", self.path.display(), String::from_utf8_lossy(&out.stderr).trim());
        }
        Ok(self.path.clone())
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            drop(c.stdin.take());
            let _ = c.wait();
        }
    }
}
