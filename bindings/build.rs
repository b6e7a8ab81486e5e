//! The extension finds libmujoco.so.3.17.0 from where it is installed: beside the mujoco wheel in
//! site-packages (`piste/_native.so` next to `mujoco/`), or in the source tree for an editable install.
fn main() {
    println!("cargo::rustc-link-arg=-Wl,-rpath,$ORIGIN/../mujoco");
    println!("cargo::rustc-link-arg=-Wl,-rpath,$ORIGIN/../../../.mujoco/lib");
}
