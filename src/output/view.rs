//! Pictures of a heap without opening a GUI: `heapseg view DIR` and `run --png`.
//!
//! - **With ParaView** (`pvbatch` on `PATH`; under `xvfb-run` when there is no
//!   `DISPLAY`, because the Debian build aborts in `--force-offscreen-rendering` without
//!   an X server): the final `.vtu` is drawn as ParaView's Point Gaussian spheres scaled by
//!   the `radius` array — the true particle size, not a glyph size — coloured by
//!   `species` (categorical, named), seen from −y (the side view of a slot: x along the
//!   heap line, z up), into a PNG. The walls are left out: in a slot the front wall
//!   would hide the heap.
//! - **Without ParaView**: the same side view as an SVG scatter plot (x against z, one
//!   series per species), so every machine gets a picture; the caller says which one it
//!   wrote.
//!
//! Both are written atomically (a temporary file in the target's directory, renamed).

use super::plot::{Axes, Series, line_plot};
use crate::error::{Error, Result};
use crate::frame::Frame;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A program on `PATH` (or the given path, if it has a directory part and is a file).
pub fn find_program(program: &str) -> Option<PathBuf> {
    let p = Path::new(program);
    if p.components().count() > 1 {
        return p.is_file().then(|| p.to_path_buf());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(program))
        .find(|c| c.is_file())
}

/// How ParaView is started here.
#[derive(Debug, Clone)]
pub struct ParaView {
    pub pvbatch: PathBuf,
    /// `xvfb-run`, when there is no `DISPLAY`.
    pub xvfb: Option<PathBuf>,
}

/// Runs of pvbatch under `xvfb-run` in all when its window cannot be opened
/// ([`ParaView::run_script`]).
pub const XVFB_TRIES: usize = 3;

impl ParaView {
    /// ParaView's `pvbatch` (`HEAPSEG_PVBATCH` overrides the name), with `xvfb-run` when
    /// there is no display; `None` when it cannot run here.
    pub fn find() -> Option<Self> {
        let name = std::env::var("HEAPSEG_PVBATCH").unwrap_or_else(|_| "pvbatch".into());
        let pvbatch = find_program(&name)?;
        if std::env::var_os("DISPLAY").is_some() {
            return Some(Self {
                pvbatch,
                xvfb: None,
            });
        }
        let xvfb = find_program("xvfb-run")?;
        Some(Self {
            pvbatch,
            xvfb: Some(xvfb),
        })
    }

    /// Run a pvbatch Python script with arguments; the error holds ParaView's output.
    ///
    /// Runs under `xvfb-run` are taken one at a time within this process: `xvfb-run -a`
    /// picks a free display by looking for lock files, so two started together can pick
    /// the same one, and when the first finishes its server goes away under the second
    /// (pvbatch then aborts creating its window; seen with two renders in parallel
    /// tests).
    ///
    /// Under `xvfb-run` a run whose pvbatch could not open its window (the X server it
    /// was given was not there: `CreateAWindow` in ParaView's abort trace) is started
    /// again, up to [`XVFB_TRIES`] times in all. Seen once in a full test suite on a
    /// loaded 2-core machine, on the second of two renders in a row; probably `-a`
    /// picked the display whose lock file the previous server had just removed while
    /// its socket was still going away. Any other failure is reported at once.
    pub fn run_script(&self, script: &Path, args: &[&std::ffi::OsStr]) -> Result<String> {
        static XVFB: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _one_at_a_time = self
            .xvfb
            .as_ref()
            .map(|_| XVFB.lock().unwrap_or_else(|e| e.into_inner()));
        let tries = if self.xvfb.is_some() { XVFB_TRIES } else { 1 };
        let mut attempt = 0;
        let (out, text) = loop {
            attempt += 1;
            let mut cmd = match &self.xvfb {
                Some(x) => {
                    let mut c = Command::new(x);
                    c.arg("-a").arg(&self.pvbatch);
                    c
                }
                None => Command::new(&self.pvbatch),
            };
            cmd.arg(script).args(args);
            let out = cmd
                .output()
                .map_err(|e| Error::Run(format!("cannot start {}: {e}", self.pvbatch.display())))?;
            let text = format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            let no_window = !out.status.success() && text.contains("CreateAWindow");
            if !no_window || attempt >= tries {
                break (out, text);
            }
            std::thread::sleep(std::time::Duration::from_millis(200 * attempt as u64));
        };
        if !out.status.success() {
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            return Err(Error::Run(format!(
                "pvbatch {} failed ({}):\n{}",
                script.display(),
                out.status,
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            )));
        }
        Ok(text)
    }
}

/// The pvbatch script of [`render_png`]: argv = vtu, png, title, species names (comma
/// separated, may be empty).
const RENDER_PY: &str = r#"
import sys
from paraview.simple import *
vtu, png, title = sys.argv[1], sys.argv[2], sys.argv[3]
view = GetActiveViewOrCreate('RenderView')
view.ViewSize = [1400, 600]
view.OrientationAxesVisibility = 0
try:
    view.UseColorPaletteForBackground = 0
except Exception:
    pass
view.Background = [1.0, 1.0, 1.0]
heap = XMLUnstructuredGridReader(FileName=[vtu])
d = Show(heap, view)
d.SetRepresentationType('Point Gaussian')
d.ShaderPreset = 'Sphere'
d.ScaleByArray = 1
d.SetScaleArray = ['POINTS', 'radius']
d.UseScaleFunction = 0
d.GaussianRadius = 1.0
ColorBy(d, ('POINTS', 'species'))
lut = GetColorTransferFunction('species')
lut.ApplyPreset('Rainbow Uniform', True)
d.SetScalarBarVisibility(view, True)
names = [n for n in sys.argv[5].split(',') if n] if len(sys.argv) > 5 else []
if names:
    lut.InterpretValuesAsCategories = 1
    ann = []
    for k, n in enumerate(names):
        ann += [str(k), n]
    lut.Annotations = ann
    lut.IndexedColors = [c for k in range(len(names)) for c in ([0.1, 0.3, 0.9], [0.9, 0.2, 0.3], [0.2, 0.7, 0.2], [0.9, 0.6, 0.1])[k % 4]]
    d.SetScalarBarVisibility(view, False)
    title += '   (' + ', '.join('%s: %s' % (n, ('blue', 'red', 'green', 'orange')[k % 4]) for k, n in enumerate(names)) + ')'
text = Text(Text=title)
td = Show(text, view)
td.Color = [0.0, 0.0, 0.0]
td.FontSize = 14
td.WindowLocation = 'Upper Center'
view.CameraParallelProjection = 1
view.CameraPosition = [0.0, -1.0, 0.0]
view.CameraFocalPoint = [0.0, 0.0, 0.0]
view.CameraViewUp = [0.0, 0.0, 1.0]
view.ResetCamera()
SaveScreenshot(png, view, ImageResolution=[1400, 600])
"#;

/// A temporary path beside `target` (same directory, so the rename is atomic).
fn temp_beside(target: &Path, ext: &str) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "view".into());
    target.with_file_name(format!(".{name}.{}.tmp.{ext}", std::process::id()))
}

/// Render the heap of `vtu` into `png` with ParaView; `species` names the colours.
pub fn render_png(
    pv: &ParaView,
    vtu: &Path,
    species: &[String],
    png: &Path,
    title: &str,
) -> Result<()> {
    if let Some(dir) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
        super::ensure_dir(dir)?;
    }
    let script = temp_beside(png, "py");
    std::fs::write(&script, RENDER_PY).map_err(|e| Error::io(&script, e))?;
    let tmp = temp_beside(png, "png");
    let names = species.join(",");
    let result = pv.run_script(
        &script,
        &[
            vtu.as_os_str(),
            tmp.as_os_str(),
            std::ffi::OsStr::new(title),
            std::ffi::OsStr::new(&names),
        ],
    );
    let _ = std::fs::remove_file(&script);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    let png_ok = std::fs::read(&tmp)
        .map(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
        .unwrap_or(false);
    if !png_ok {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::Run(format!(
            "pvbatch wrote no PNG for {} (see ParaView's output above)",
            vtu.display()
        )));
    }
    std::fs::rename(&tmp, png).map_err(|e| Error::io(png, e))
}

/// The side view of `frame` (x against z, one series per species) as an SVG.
pub fn render_svg(frame: &Frame, species: &[String], svg: &Path, title: &str) -> Result<()> {
    let mut by: Vec<Vec<(f64, f64)>> = vec![Vec::new(); species.len().max(1)];
    for p in &frame.particles {
        let k = (p.species as usize).min(by.len() - 1);
        by[k].push((p.position[0], p.position[2]));
    }
    let series: Vec<Series> = by
        .into_iter()
        .enumerate()
        .filter(|(_, v)| !v.is_empty())
        .map(|(k, v)| {
            let name = species
                .get(k)
                .cloned()
                .unwrap_or_else(|| format!("species {k}"));
            Series::points(name, v)
        })
        .collect();
    line_plot(
        svg,
        &Axes {
            title: title.into(),
            x_label: "x [m]".into(),
            y_label: "z [m]".into(),
            x_range: None,
            y_range: None,
        },
        &series,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// A stand-in for pvbatch that fails `fails` times with `message`, then prints "ok";
    /// and a stand-in for `xvfb-run -a CMD...` that runs CMD. Returns the ParaView and
    /// the script whose `.count` file counts the runs.
    fn fake(dir: &Path, fails: u32, message: &str) -> (ParaView, PathBuf) {
        let write = |name: &str, body: String| {
            let p = dir.join(name);
            std::fs::write(&p, body).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
            p
        };
        let pvbatch = write(
            "pvbatch",
            format!(
                "#!/bin/sh\nc=$(cat \"$1.count\" 2>/dev/null || echo 0)\nc=$((c+1))\necho $c > \"$1.count\"\nif [ $c -le {fails} ]; then echo '{message}' >&2; exit 134; fi\necho ok\n"
            ),
        );
        let xvfb = write("xvfb-run", "#!/bin/sh\nshift\nexec \"$@\"\n".into());
        let script = dir.join("s.py");
        std::fs::write(&script, "").unwrap();
        (
            ParaView {
                pvbatch,
                xvfb: Some(xvfb),
            },
            script,
        )
    }

    fn runs(script: &Path) -> u32 {
        let c = std::fs::read_to_string(script.with_extension("py.count")).unwrap();
        c.trim().parse().unwrap()
    }

    #[test]
    fn a_window_that_cannot_open_under_xvfb_is_tried_again() {
        let abort = "5 0x7f vtkXOpenGLRenderWindow::CreateAWindow() + 847";
        let d = tempfile::tempdir().unwrap();
        let (pv, script) = fake(d.path(), 1, abort);
        assert!(pv.run_script(&script, &[]).unwrap().contains("ok"));
        assert_eq!(runs(&script), 2);

        // never opens: reported after XVFB_TRIES runs, with ParaView's output
        let d = tempfile::tempdir().unwrap();
        let (pv, script) = fake(d.path(), 99, abort);
        let e = pv.run_script(&script, &[]).unwrap_err().to_string();
        assert!(e.contains("CreateAWindow"), "{e}");
        assert_eq!(runs(&script), XVFB_TRIES as u32);

        // any other failure: at once
        let d = tempfile::tempdir().unwrap();
        let (pv, script) = fake(d.path(), 1, "Traceback: NameError");
        let e = pv.run_script(&script, &[]).unwrap_err().to_string();
        assert!(e.contains("NameError"), "{e}");
        assert_eq!(runs(&script), 1);

        // without xvfb-run (a display): one run
        let d = tempfile::tempdir().unwrap();
        let (mut pv, script) = fake(d.path(), 1, abort);
        pv.xvfb = None;
        assert!(pv.run_script(&script, &[]).is_err());
        assert_eq!(runs(&script), 1);
    }
}
