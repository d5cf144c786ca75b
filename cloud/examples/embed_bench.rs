use std::path::{Path, PathBuf};
use std::time::Instant;
use same_cloud::db::{DEFAULT_DB_PATH, Database};
use same_cloud::embed::MiniLm;
use same_cloud::index::unit_text;
fn main() {
    let t = Instant::now();
    let db = Database::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_DB_PATH)).unwrap();
    eprintln!("db {:?}", t.elapsed());
    let t = Instant::now();
    let m = MiniLm::load(&PathBuf::from("/tmp/models-test/minilm")).unwrap();
    eprintln!("load {:?}", t.elapsed());
    let texts: Vec<String> = db.units().iter().step_by(12).take(640).map(unit_text).collect();
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let t = Instant::now();
    let e = m.embed(&refs).unwrap();
    eprintln!("embed {} in {:?}", e.len(), t.elapsed());
}
