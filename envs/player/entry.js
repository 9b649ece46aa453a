// The report's 3D player loads this bundle as a classic script (file:// pages cannot load ES
// modules in Chromium): three.js and its OrbitControls as one global THREE.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

window.THREE = Object.assign({ OrbitControls }, THREE);
