// Shared by the browser test and the figures script: puppeteer-core from the
// build's node_modules, driving Debian's chromium headless with WebGL on
// SwiftShader (the only GL that works without a GPU here).
import { createRequire } from 'node:module';
import fs from 'node:fs';
import path from 'node:path';

export function parseArgs(argv) {
  const args = {};
  for (let i = 0; i < argv.length; ++i) {
    if (!argv[i].startsWith('--')) throw new Error(`unexpected argument '${argv[i]}'`);
    const key = argv[i].slice(2);
    const next = argv[i + 1];
    if (next === undefined || next.startsWith('--')) args[key] = true;
    else { args[key] = next; ++i; }
  }
  return args;
}

export function loadPuppeteer(nodeModules) {
  if (!nodeModules || !fs.existsSync(path.join(nodeModules, 'puppeteer-core'))) {
    throw new Error(`no puppeteer-core under '${nodeModules}' (the build's npm ci installs it: build/web/page/npm/node_modules)`);
  }
  return createRequire(path.resolve(nodeModules, 'noop.js'))('puppeteer-core');
}

export const kChromiumArgs = ['--headless', '--no-sandbox', '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'];

export async function launch(puppeteer, chromium) {
  return puppeteer.launch({
    executablePath: chromium || '/usr/bin/chromium',
    headless: true,
    args: kChromiumArgs,
    protocolTimeout: 60000,
  });
}

export async function openPage(browser, url, log) {
  const page = await browser.newPage();
  await page.setViewport({ width: 1400, height: 1000 });
  page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') log(`  [browser ${m.type()}] ${m.text()}`); });
  page.on('pageerror', (e) => log(`  [page error] ${e.message}`));
  await page.goto(url, { waitUntil: 'load', timeout: 30000 });
  await page.waitForFunction(() => window.motionsearchPage && window.motionsearchPage.ready, { timeout: 30000 });
  return page;
}

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
