//! The ESI as written: its devices and their identities, and the refusals of a bad directory.

use super::*;

#[test]
fn the_document_names_both_device_types_with_their_identity_and_pdos() {
    let devices = arm_device_types().unwrap();
    let xml = esi_xml(&devices);
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"utf-8\"?>"));
    assert!(
        xml.contains(r##"<Type ProductCode="#x00000402" RevisionNo="#x00000001">IAAC-JD7</Type>"##)
    );
    assert!(
        xml.contains(r##"<Type ProductCode="#x00000006" RevisionNo="#x00000001">IAAC-FT6</Type>"##)
    );
    assert!(xml.contains(r#"<CoE SdoInfo="true" PdoAssign="true" PdoConfig="true"/>"#));
    assert!(xml.contains("<AssignActivate>#x0300</AssignActivate>"));
    assert_eq!(xml.matches("<RxPdo ").count(), 1);
    assert_eq!(xml.matches("<TxPdo ").count(), 2);
    assert_eq!(xml.matches("<Device ").count(), 2);
}

#[test]
fn a_bad_directory_is_refused_in_one_line_naming_it() {
    let missing = Path::new("/nonexistent/esi-dir");
    let e = write_esi(missing).unwrap_err().to_string();
    assert_eq!(
        e,
        "esi: /nonexistent/esi-dir: does not exist; want an existing, writable directory"
    );
    let file = std::env::current_exe().unwrap();
    let e = write_esi(&file).unwrap_err().to_string();
    assert!(e.contains("is not a directory"), "{e}");
    assert!(!e.contains('\n'));
    // A directory no file can be created in (even by root): procfs.
    let e = write_esi(Path::new("/proc")).unwrap_err().to_string();
    assert!(e.starts_with("esi: /proc: cannot be written ("), "{e}");
    assert!(!e.contains('\n'));
}
