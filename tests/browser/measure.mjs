// Timing of a real-time run with the live scope under load from the page side
// (runner/README.md, "Live scope and tuning", measurements): opens N tabs of the
// scope's URL in Debian's chromium (headless), each drawing at up to 60 Hz, until the
// run ends. The browser starts first; the URL is then read from the runner's stderr
// file (polled). Usage: node tests/browser/measure.mjs STDERR_FILE N
import { chromium } from 'playwright-core';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

const [errFile, n] = [process.argv[2], Number(process.argv[3] || 10)];
const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'scope-measure-'));
const ctx = await chromium.launchPersistentContext(dir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
fs.writeFileSync(errFile + '.ready', '');
let url = null;
while (!url) {
  await new Promise((r) => setTimeout(r, 100));
  const m = fs.existsSync(errFile) && /(http:\/\/127\.0\.0\.1:\d+\/\?token=[0-9a-f]+)/.exec(fs.readFileSync(errFile, 'utf8'));
  if (m) url = m[1];
}
const pages = [];
for (let i = 0; i < n; i++) {
  const p = await ctx.newPage();
  await p.goto(url);
  pages.push(p);
}
// until the run has stopped (the page says so) or 120 s
await pages[0].waitForFunction(() => document.querySelector('#state').textContent.startsWith('stopped'), null, { timeout: 120000 }).catch(() => {});
const frames = await Promise.all(pages.map((p) => p.evaluate(() => window.scope.frames).catch(() => -1)));
console.log(`tabs: ${n}, frames drawn per tab: ${frames.join(' ')}`);
await ctx.close();
fs.rmSync(dir, { recursive: true, force: true });
