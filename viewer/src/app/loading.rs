//! Opening files: on a background thread for the window, so that big models do not freeze it,
//! and synchronously for tests and the benchmark.

use super::{Colouring, Viewer};
use crate::camera::Camera;
use crate::doc::{self, Document};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::Instant;

/// A file being opened in the background.
pub(super) struct Loading {
    pub(super) path: PathBuf,
    started: Instant,
    result: Receiver<Result<Document, String>>,
}

impl Viewer {
    /// Opens `path` on a background thread; the current document stays until it is loaded.
    pub fn open(&mut self, path: &Path) {
        self.open_text = path.display().to_string();
        let (tx, rx) = mpsc::channel();
        let p = path.to_path_buf();
        std::thread::spawn(move || {
            let _ = tx.send(doc::open(&p));
        });
        self.status = format!("opening {}…", path.display());
        self.loading = Some(Loading {
            path: path.to_path_buf(),
            started: Instant::now(),
            result: rx,
        });
    }

    /// True while a file is being opened in the background.
    pub fn is_loading(&self) -> bool {
        self.loading.is_some()
    }

    /// Takes the background load's result if it has arrived.
    pub fn poll_loading(&mut self) {
        let Some(l) = &self.loading else { return };
        let result = match l.result.try_recv() {
            Ok(r) => r,
            Err(TryRecvError::Empty) => return,
            // The loader panicked: say so rather than spin forever.
            Err(TryRecvError::Disconnected) => Err(format!(
                "{}: the loader stopped unexpectedly",
                l.path.display()
            )),
        };
        let l = self.loading.take().expect("checked above");
        self.finish_open(&l.path, result, l.started);
    }

    /// Opens `path` now, replacing the document; on failure the error panel shows why and the
    /// previous document is closed.
    pub fn open_now(&mut self, path: &Path) {
        self.open_text = path.display().to_string();
        // A synchronous open wins over a background one still running.
        self.loading = None;
        let t = Instant::now();
        self.finish_open(path, doc::open(path), t);
    }

    fn finish_open(&mut self, path: &Path, result: Result<Document, String>, t: Instant) {
        match result {
            Ok(d) => {
                self.alphas = match &d {
                    Document::Model(m) => m.parts.iter().map(|p| vec![0.0; p.gp.rank()]).collect(),
                    _ => Vec::new(),
                };
                // Distances are what a registration is opened for.
                self.colouring = match &d {
                    Document::Registration(_) => Colouring::Heat,
                    _ => Colouring::Plain,
                };
                self.status = format!(
                    "opened {} {} in {:.2} s",
                    d.kind(),
                    path.display(),
                    t.elapsed().as_secs_f64()
                );
                self.doc = Some(d);
                self.error = None;
            }
            Err(e) => {
                self.doc = None;
                self.alphas.clear();
                self.status = format!("could not open {}", path.display());
                self.error = Some(e);
            }
        }
        self.camera = Camera::default();
        self.frame = None;
        self.fit_textures = None;
        self.changed();
    }
}
