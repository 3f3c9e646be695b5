// One 3D skeleton view: a BVH (three.js BVHLoader) drawn as bone lines, posed
// at any time of its clip, turned so that the root faces +Z at a chosen start
// frame (the start of the matched range), so that a query and a hit side by
// side face the same way whatever their takes' headings.
import * as THREE from 'three';
import { BVHLoader } from 'three/addons/loaders/BVHLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const kBackground = 0x1d2330;
const kBoneColor = new THREE.Color(0x9fb3d9);
const kHighlightColor = new THREE.Color(0xffa431);

export class SkeletonView {
  constructor(canvas) {
    this.canvas = canvas;
    // preserveDrawingBuffer: the browser tests read the canvas's pixels back.
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(1);
    this.renderer.setSize(canvas.width, canvas.height, false);
    this.renderer.setClearColor(kBackground);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(40, canvas.width / canvas.height, 0.01, 1e5);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.addEventListener('change', () => { this.dirty = true; });
    this.grid = null;
    this.holder = null;  // turns and centres the skeleton
    this.loaded = false;
    this.dirty = true;
    this.renderer.render(this.scene, this.camera);
  }

  // bvhText: the animation's BVH; jointNodes: per joint in file order, its leaf
  // node ("" for none); firstFrame: the take frame of the BVH's frame 0;
  // startFrame: the take frame that time 0 of the player means.
  load({ bvhText, jointNodes, fps, firstFrame, startFrame }) {
    this.unload();
    const result = new BVHLoader().parse(bvhText);
    const bones = result.skeleton.bones;
    this.root = bones[0];
    this.holder = new THREE.Group();
    this.holder.add(this.root);
    this.scene.add(this.holder);
    this.mixer = new THREE.AnimationMixer(this.root);
    this.mixer.clipAction(result.clip).play();
    this.clipDuration = result.clip.duration;
    this.fps = fps;
    this.frameTime = 1 / fps;
    this.startTime = Math.max(0, (startFrame - firstFrame) / fps);

    // Each joint's leaf node; an end site belongs to its parent joint's.
    let j = 0;
    for (const b of bones) {
      if (b.name === 'ENDSITE') b.userData.node = b.parent && b.parent.userData.node || '';
      else b.userData.node = (jointNodes && jointNodes[j++]) || '';
    }
    this.segments = bones.filter((b) => b.parent && b.parent.isBone).map((b) => [b.parent, b]);
    const positions = new Float32Array(this.segments.length * 6);
    const colors = new Float32Array(this.segments.length * 6);
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
    geometry.setAttribute('color', new THREE.BufferAttribute(colors, 3));
    this.lines = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ vertexColors: true, depthTest: false }));
    this.lines.frustumCulled = false;
    this.scene.add(this.lines);
    this.bonesList = bones;

    this.faceForward();
    this.setHighlight(new Set());
    this.loaded = true;
    this.setTime(0);
  }

  unload() {
    if (this.holder) this.scene.remove(this.holder);
    if (this.lines) {
      this.scene.remove(this.lines);
      this.lines.geometry.dispose();
    }
    if (this.grid) this.scene.remove(this.grid);
    this.holder = this.lines = this.grid = null;
    this.loaded = false;
    this.dirty = true;
  }

  // The root's heading at the start frame becomes +Z and its floor position the origin.
  faceForward() {
    this.mixer.setTime(this.startTime);
    this.holder.rotation.set(0, 0, 0);
    this.holder.position.set(0, 0, 0);
    this.holder.updateMatrixWorld(true);
    const q = this.root.getWorldQuaternion(new THREE.Quaternion());
    const forward = new THREE.Vector3(0, 0, 1).applyQuaternion(q);
    const heading = Math.atan2(forward.x, forward.z);
    this.holder.rotation.y = -heading;
    this.holder.updateMatrixWorld(true);
    const p = this.root.getWorldPosition(new THREE.Vector3());
    this.holder.position.set(-p.x, 0, -p.z);
    this.holder.updateMatrixWorld(true);

    // Frame the camera on the skeleton's size at the start.
    const box = new THREE.Box3();
    const v = new THREE.Vector3();
    for (const b of this.bonesList) box.expandByPoint(b.getWorldPosition(v));
    const size = box.getSize(new THREE.Vector3());
    const height = Math.max(size.y, size.x, size.z, 1e-3);
    this.groundY = box.min.y;
    const centre = new THREE.Vector3(0, box.min.y + size.y / 2, 0);
    this.camera.position.set(height * 0.9, centre.y + height * 0.35, height * 1.7);
    this.controls.target.copy(centre);
    this.camera.near = height / 100;
    this.camera.far = height * 200;
    this.camera.updateProjectionMatrix();
    this.controls.update();
    this.grid = new THREE.GridHelper(height * 8, 16, 0x445066, 0x2e3648);
    this.grid.position.y = this.groundY;
    this.scene.add(this.grid);
    this.followOffset = new THREE.Vector3();
  }

  setHighlight(leaves) {
    if (!this.lines) return;
    const colors = this.lines.geometry.attributes.color.array;
    this.segments.forEach(([, child], i) => {
      const c = leaves.has(child.userData.node) ? kHighlightColor : kBoneColor;
      for (let k = 0; k < 2; ++k) c.toArray(colors, i * 6 + k * 3);
    });
    this.lines.geometry.attributes.color.needsUpdate = true;
    this.dirty = true;
  }

  // Poses the skeleton at player time t (seconds from the start frame),
  // clamped to the clip.
  setTime(t) {
    if (!this.loaded) return;
    const clipTime = Math.min(Math.max(this.startTime + t, 0), Math.max(0, this.clipDuration - 1e-6));
    this.mixer.setTime(clipTime);
    this.holder.updateMatrixWorld(true);
    const positions = this.lines.geometry.attributes.position.array;
    const a = new THREE.Vector3();
    const b = new THREE.Vector3();
    this.segments.forEach(([parent, child], i) => {
      parent.getWorldPosition(a).toArray(positions, i * 6);
      child.getWorldPosition(b).toArray(positions, i * 6 + 3);
    });
    this.lines.geometry.attributes.position.needsUpdate = true;
    // The camera follows the root over the floor, so a walk stays in view.
    const root = this.root.getWorldPosition(a);
    const shift = new THREE.Vector3(root.x, 0, root.z).sub(this.followOffset);
    this.camera.position.add(shift);
    this.controls.target.add(shift);
    this.followOffset.set(root.x, 0, root.z);
    this.controls.update();
    this.dirty = true;
  }

  // Seconds the clip runs after the start frame.
  remaining() {
    return this.loaded ? Math.max(0, this.clipDuration - this.startTime) : 0;
  }

  render() {
    if (!this.dirty) return false;
    this.renderer.render(this.scene, this.camera);
    this.dirty = false;
    return true;
  }
}
