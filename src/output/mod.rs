//! Files a run writes. CSV series are appended and flushed as they are sampled, so a run
//! that stops early keeps everything it had written.

pub mod summary;
pub mod vtu;

pub use summary::Summary;

/// The `code_version` a run writes into `summary.json` (and a sweep checks before reusing it).
pub fn code_version() -> String {
    format!("slidewave {}", env!("CARGO_PKG_VERSION"))
}

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// An append-only CSV series with a fixed header.
pub struct Series {
    w: BufWriter<File>,
    pub path: PathBuf,
}

impl Series {
    pub fn create(path: &Path, header: &[String]) -> std::io::Result<Self> {
        let mut w = BufWriter::new(File::create(path)?);
        writeln!(w, "{}", header.join(","))?;
        Ok(Series { w, path: path.to_path_buf() })
    }

    /// Reopens a series a checkpoint left at `len` bytes: what was written after the checkpoint
    /// is cut off, and rows are appended from there. A file whose header is not `header` (a run
    /// started by a build that wrote other columns) is refused before anything is cut.
    pub fn reopen(path: &Path, len: u64, header: &[String]) -> std::io::Result<Self> {
        let want = header.join(",");
        let mut first = String::new();
        std::io::BufRead::read_line(&mut std::io::BufReader::new(File::open(path)?), &mut first)?;
        if first.trim_end() != want {
            return Err(std::io::Error::other(format!(
                "its columns `{}` are not the ones this build writes, `{want}`: the run was started by another build",
                first.trim_end()
            )));
        }
        let f = std::fs::OpenOptions::new().write(true).open(path)?;
        let now = f.metadata()?.len();
        if now < len {
            return Err(std::io::Error::other(format!(
                "it has {now} bytes, fewer than the {len} it had at the checkpoint"
            )));
        }
        f.set_len(len)?;
        let mut f = f;
        std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0))?;
        Ok(Series { w: BufWriter::new(f), path: path.to_path_buf() })
    }

    /// Writes one row; `None` values are written as empty fields (no value, e.g. a dry gauge).
    pub fn row(&mut self, t: f64, values: &[Option<f64>]) -> std::io::Result<()> {
        write!(self.w, "{t:.9}")?;
        for v in values {
            match v {
                Some(v) => write!(self.w, ",{v:.9e}")?,
                None => write!(self.w, ",")?,
            }
        }
        writeln!(self.w)?;
        self.w.flush()
    }

    /// Writes a row with a leading text field after t (bodies.csv has the body name there).
    pub fn row_named(&mut self, t: f64, name: &str, values: &[f64]) -> std::io::Result<()> {
        write!(self.w, "{t:.9},{name}")?;
        for v in values {
            write!(self.w, ",{v:.9e}")?;
        }
        writeln!(self.w)?;
        self.w.flush()
    }
}

/// Writes a free-surface profile y(x) as `x,y` rows.
pub fn write_profile(path: &Path, xs: &[f64], ys: &[Option<f64>]) -> std::io::Result<()> {
    let mut w = BufWriter::new(File::create(path)?);
    writeln!(w, "x,y")?;
    for (x, y) in xs.iter().zip(ys) {
        match y {
            Some(y) => writeln!(w, "{x:.6},{y:.6}")?,
            None => writeln!(w, "{x:.6},")?,
        }
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::Series;

    /// Resuming cuts a series back to the checkpoint's length, and refuses one whose header is
    /// not the build's, leaving it as it was.
    #[test]
    fn reopen_cuts_back_and_refuses_other_columns() {
        let dir = std::env::temp_dir().join(format!("slidewave_series_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("runup.csv");
        let h = |c: &[&str]| c.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let mut s = Series::create(&p, &h(&["t", "coast"])).unwrap();
        s.row(0.0, &[Some(1.0)]).unwrap();
        let len = std::fs::metadata(&p).unwrap().len();
        s.row(0.1, &[Some(2.0)]).unwrap();
        drop(s);
        let before = std::fs::read_to_string(&p).unwrap();
        let e = Series::reopen(&p, len, &h(&["t", "coast", "coast_any"])).err().expect("refused");
        assert!(e.to_string().contains("t,coast"), "{e}");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), before);
        drop(Series::reopen(&p, len, &h(&["t", "coast"])).unwrap());
        assert_eq!(std::fs::metadata(&p).unwrap().len(), len);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
