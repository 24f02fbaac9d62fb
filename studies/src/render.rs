//! SVG figures rendered to PNG, so that they show where SVG does not (a README on a code
//! host, an image viewer, a slide). The SVG stays the figure of record: it is what the plot
//! code writes, the PNG is drawn from it by `resvg` with the system's fonts.

use crate::error::StudyError;
use resvg::{tiny_skia, usvg};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// Pixels per SVG unit of the PNG renderings (2: sharp on high-density screens).
pub const PNG_SCALE: f32 = 2.0;

/// Sans-serif families tried for the figures' text, in order.
const SANS_FAMILIES: [&str; 7] =
    ["Arial", "Helvetica", "DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans", "Bitstream Vera Sans"];

/// The system's fonts, loaded once per process. An empty database (a machine without
/// fonts) still renders every line and marker, without the labels; a warning says so once.
fn fonts() -> &'static usvg::FontdbResolver {
    static FONTS: OnceLock<usvg::FontdbResolver> = OnceLock::new();
    FONTS.get_or_init(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_system_fonts();
        if db.is_empty() {
            eprintln!("warning: no system fonts found: the PNG figures have no text (the SVG files have it)");
        }
        // the figures ask for "sans-serif", which fontdb maps to Arial: map it to a sans
        // family this machine has (else the labels would silently go missing)
        let families: Vec<String> = db.faces().flat_map(|f| f.families.iter().map(|(n, _)| n.clone())).collect();
        let has = |name: &str| families.iter().any(|f| f == name);
        if let Some(sans) =
            SANS_FAMILIES.iter().find(|n| has(n)).map(|n| n.to_string()).or_else(|| families.first().cloned())
        {
            db.set_sans_serif_family(sans);
        }
        let db = Arc::new(db);
        usvg::FontdbResolver::new(move || db)
    })
}

/// The PNG beside an SVG file: the same name with `.png`.
pub fn png_path(svg: &Path) -> PathBuf {
    svg.with_extension("png")
}

fn render_error(path: &Path, reason: String) -> StudyError {
    StudyError::Render { path: path.to_path_buf(), reason }
}

/// Render an SVG document to a PNG file at [`PNG_SCALE`].
///
/// # Errors
/// An SVG the renderer cannot parse, or an I/O error, with the file named.
pub fn svg_to_png(svg: &str, png: &Path) -> Result<(), StudyError> {
    let resolvers = usvg::Resolvers { font: fonts(), ..usvg::Resolvers::default() };
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default(), &resolvers)
        .map_err(|e| render_error(png, format!("cannot render the SVG: {e}")))?;
    let size = tree.size().to_int_size().scale_by(PNG_SCALE).ok_or_else(|| render_error(png, "empty figure".into()))?;
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| render_error(png, format!("figure too large ({} × {} px)", size.width(), size.height())))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::from_scale(PNG_SCALE, PNG_SCALE), &mut pixmap.as_mut());
    let bytes = pixmap.encode_png().map_err(|e| render_error(png, format!("cannot encode: {e}")))?;
    crate::durable::write_atomic(png, &bytes)
}

/// Write an SVG document and its PNG rendering beside it, each atomically; the two files'
/// paths.
///
/// # Errors
/// An I/O or rendering error, with the file named.
pub fn write_svg_and_png(path: &Path, svg: &str) -> Result<Vec<PathBuf>, StudyError> {
    crate::durable::write_atomic(path, svg.as_bytes())?;
    let png = png_path(path);
    svg_to_png(svg, &png)?;
    Ok(vec![path.to_path_buf(), png])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rendered PNG has the SVG's size times the scale and the drawn colour where the SVG
    /// draws it (decoded with tiny-skia's own PNG reader).
    #[test]
    fn a_rendered_figure_has_the_svg_size_and_its_pixels() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" width="40" height="20"><rect x="20" y="0" width="20" height="20" fill="#ff0000"/></svg>"##;
        let dir = std::env::temp_dir().join(format!("render_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let files = write_svg_and_png(&dir.join("f.svg"), svg).unwrap();
        assert_eq!(files[1], dir.join("f.png"));
        let png = tiny_skia::Pixmap::load_png(&files[1]).unwrap();
        assert_eq!((png.width(), png.height()), (80, 40));
        let at = |x: u32, y: u32| png.pixel(x, y).unwrap();
        assert_eq!((at(10, 20).red(), at(10, 20).green()), (255, 255), "white background");
        assert_eq!((at(60, 20).red(), at(60, 20).green()), (255, 0), "the red rectangle");
        assert!(svg_to_png("<svg", &dir.join("bad.png")).unwrap_err().to_string().contains("bad.png"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
