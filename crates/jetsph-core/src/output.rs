//! Files a run writes: particle frames as VTK XML unstructured grids (`.vtu`, read by ParaView)
//! and CSV, and the gauge table `gauges.csv`. Frames (and the summary) are written whole or not
//! at all ([`PartFile`]).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file written under a temporary name (`<name>.part`) and renamed to its own name only once
/// it is complete and on disk (fsync): a crash mid-write leaves no half frame under the name a
/// reader, or a server listing the frame, looks for.
pub struct PartFile {
    out: BufWriter<File>,
    part: PathBuf,
    path: PathBuf,
}

impl PartFile {
    pub fn create(path: &Path) -> io::Result<Self> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        Ok(Self {
            out: BufWriter::new(File::create(&part)?),
            part,
            path: path.to_path_buf(),
        })
    }

    /// Flushes, fsyncs and renames the file to its own name.
    pub fn commit(self) -> io::Result<()> {
        let file = self
            .out
            .into_inner()
            .map_err(io::IntoInnerError::into_error)?;
        file.sync_all()?;
        std::fs::rename(&self.part, &self.path)
    }
}

impl Write for PartFile {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        self.out.write(bytes)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

use crate::equation_of_state::Tait;
use crate::particles::Particles;

/// A frame as CSV: `x,y[,z],vx,vy[,vz],density,pressure`, one particle a row.
pub fn write_frame_csv<const D: usize>(
    path: &Path,
    particles: &Particles<D>,
    eos: &Tait,
) -> io::Result<()> {
    let mut out = PartFile::create(path)?;
    let axes = ["x", "y", "z"];
    let mut header = String::new();
    for axis in &axes[..D] {
        write!(header, "{axis},").ok();
    }
    for axis in &axes[..D] {
        write!(header, "v{axis},").ok();
    }
    header.push_str("density,pressure\n");
    out.write_all(header.as_bytes())?;
    let mut line = String::with_capacity(160);
    for i in 0..particles.len() {
        line.clear();
        for k in 0..D {
            write!(line, "{},", particles.position[i][k]).ok();
        }
        for k in 0..D {
            write!(line, "{},", particles.velocity[i][k]).ok();
        }
        let rho = particles.density[i];
        writeln!(line, "{},{}", rho, eos.pressure(rho)).ok();
        out.write_all(line.as_bytes())?;
    }
    out.commit()
}

/// A frame as a VTK XML unstructured grid of vertex cells, with point data velocity (m/s),
/// density (kg/m^3), pressure (Pa) and id, and the simulated time as field data `TimeValue`.
pub fn write_frame_vtu<const D: usize>(
    path: &Path,
    particles: &Particles<D>,
    eos: &Tait,
    time: f64,
) -> io::Result<()> {
    let n = particles.len();
    let mut out = PartFile::create(path)?;
    writeln!(out, r#"<?xml version="1.0"?>"#)?;
    writeln!(
        out,
        r#"<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">"#
    )?;
    writeln!(out, "<UnstructuredGrid>")?;
    writeln!(
        out,
        r#"<FieldData><DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" format="ascii">{time}</DataArray></FieldData>"#
    )?;
    writeln!(out, r#"<Piece NumberOfPoints="{n}" NumberOfCells="{n}">"#)?;
    // VTK points are always three-dimensional; 2D frames lie in z = 0.
    writeln!(
        out,
        r#"<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">"#
    )?;
    let mut line = String::with_capacity(96);
    let vector_line = |line: &mut String, v: &[f64]| {
        line.clear();
        for k in 0..3 {
            write!(line, "{} ", v.get(k).copied().unwrap_or(0.0)).ok();
        }
        line.push('\n');
    };
    for x in &particles.position {
        vector_line(&mut line, x.as_slice());
        out.write_all(line.as_bytes())?;
    }
    writeln!(out, "</DataArray></Points>")?;
    writeln!(out, "<Cells>")?;
    writeln!(
        out,
        r#"<DataArray type="Int64" Name="connectivity" format="ascii">"#
    )?;
    write_sequence(&mut out, (0..n).map(|i| i as u64))?;
    writeln!(out, "</DataArray>")?;
    writeln!(
        out,
        r#"<DataArray type="Int64" Name="offsets" format="ascii">"#
    )?;
    write_sequence(&mut out, (1..=n).map(|i| i as u64))?;
    writeln!(out, "</DataArray>")?;
    writeln!(
        out,
        r#"<DataArray type="UInt8" Name="types" format="ascii">"#
    )?;
    // VTK_VERTEX = 1
    write_sequence(&mut out, std::iter::repeat_n(1u64, n))?;
    writeln!(out, "</DataArray>")?;
    writeln!(out, "</Cells>")?;
    writeln!(out, r#"<PointData Scalars="pressure" Vectors="velocity">"#)?;
    writeln!(
        out,
        r#"<DataArray type="Float64" Name="velocity" NumberOfComponents="3" format="ascii">"#
    )?;
    for v in &particles.velocity {
        vector_line(&mut line, v.as_slice());
        out.write_all(line.as_bytes())?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(
        out,
        r#"<DataArray type="Float64" Name="density" format="ascii">"#
    )?;
    for rho in &particles.density {
        writeln!(out, "{rho}")?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(
        out,
        r#"<DataArray type="Float64" Name="pressure" format="ascii">"#
    )?;
    for rho in &particles.density {
        writeln!(out, "{}", eos.pressure(*rho))?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Int64" Name="id" format="ascii">"#)?;
    write_sequence(&mut out, particles.id.iter().map(|&id| u64::from(id)))?;
    writeln!(out, "</DataArray>")?;
    writeln!(out, "</PointData>")?;
    writeln!(out, "</Piece>")?;
    writeln!(out, "</UnstructuredGrid>")?;
    writeln!(out, "</VTKFile>")?;
    out.commit()
}

fn write_sequence(out: &mut impl Write, values: impl Iterator<Item = u64>) -> io::Result<()> {
    let mut line = String::with_capacity(256);
    for (k, v) in values.enumerate() {
        write!(line, "{v} ").ok();
        if k % 16 == 15 {
            line.push('\n');
            out.write_all(line.as_bytes())?;
            line.clear();
        }
    }
    line.push('\n');
    out.write_all(line.as_bytes())
}

/// `gauges.csv`: a `time` column, then one column per gauge column; an empty field where the
/// gauge had nothing to measure.
pub struct GaugeTable {
    out: BufWriter<File>,
}

impl GaugeTable {
    pub fn create(path: &Path, columns: &[String]) -> io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        write!(out, "time")?;
        for c in columns {
            write!(out, ",{c}")?;
        }
        writeln!(out)?;
        Ok(Self { out })
    }

    pub fn row(&mut self, time: f64, values: &[Option<f64>]) -> io::Result<()> {
        write!(self.out, "{time}")?;
        for v in values {
            match v {
                Some(v) => write!(self.out, ",{v}")?,
                None => write!(self.out, ",")?,
            }
        }
        writeln!(self.out)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Role;
    use crate::vector::Vector;

    #[test]
    fn frames_hold_every_particle() {
        let dir = std::env::temp_dir().join(format!("jetsph-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut p = Particles::<2>::default();
        for i in 0..40 {
            p.push(
                Vector([i as f64, 1.0]),
                Vector([0.5, -0.5]),
                1001.0,
                Role::Fluid,
                i,
            );
        }
        let eos = Tait::new(1000.0, 10.0, 7.0);
        write_frame_csv(&dir.join("f.csv"), &p, &eos).unwrap();
        let csv = std::fs::read_to_string(dir.join("f.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "x,y,vx,vy,density,pressure");
        assert_eq!(lines.len(), 41);
        assert!(lines[1].starts_with("0,1,0.5,-0.5,1001,"));
        write_frame_vtu(&dir.join("f.vtu"), &p, &eos, 0.25).unwrap();
        let vtu = std::fs::read_to_string(dir.join("f.vtu")).unwrap();
        assert!(vtu.contains(r#"NumberOfPoints="40""#));
        assert!(vtu.contains("TimeValue"));
        assert_eq!(
            vtu.matches("<DataArray").count(),
            vtu.matches("</DataArray>").count()
        );
        let mut table =
            GaugeTable::create(&dir.join("g.csv"), &["a".into(), "b.x".into()]).unwrap();
        table.row(0.5, &[Some(1.5), None]).unwrap();
        table.flush().unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join("g.csv")).unwrap(),
            "time,a,b.x\n0.5,1.5,\n"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
