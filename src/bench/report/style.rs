//! The page's inline style and script (inline: the page must work offline).

/// The page's style (inline: the page must work offline).
pub(super) const CSS: &str = r#"
:root{--bg:#f4f6fa;--fg:#1b2433;--mut:#667085;--line:#e3e7ee;--card:#fff;--ok:#16a34a;--okbg:#dcfce7;
--bad:#dc2626;--badbg:#fee2e2;--warn:#d97706;--warnbg:#fef3c7;--muted:#6b7280;--mutedbg:#eef0f4;
--acc:#2563eb;--band:#bfd3fb}
*{box-sizing:border-box}
body{margin:0;background:var(--bg);color:var(--fg);font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif}
code,.id,.out,pre{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,"DejaVu Sans Mono",monospace}
.wrap{max-width:1240px;margin:0 auto;padding:0 24px}
.top{background:linear-gradient(120deg,#0f1b33,#1d3a72);color:#fff;padding:26px 0 22px}
.top h1{margin:0;font-size:26px;letter-spacing:.2px}.top h1 span{font-weight:400;opacity:.7}
.meta{margin:8px 0 0;display:flex;flex-wrap:wrap;gap:6px 18px;opacity:.92}
.meta code{background:rgba(255,255,255,.14);padding:1px 6px;border-radius:4px}
.meta .out{opacity:.7}
h2{font-size:18px;margin:30px 0 12px}
h3{font-size:14px;margin:0 0 10px;color:#344054}
.cards{display:grid;grid-template-columns:repeat(auto-fit,minmax(230px,1fr));gap:14px;margin-top:-0px;padding-top:20px}
.card{background:var(--card);border:1px solid var(--line);border-radius:12px;padding:16px 18px;box-shadow:0 1px 2px rgba(16,24,40,.05)}
.card .label{color:var(--mut);font-size:12px;text-transform:uppercase;letter-spacing:.6px;font-weight:600}
.card .big{font-size:34px;font-weight:700;margin:4px 0 8px;font-variant-numeric:tabular-nums}
.card .sub{color:var(--mut);font-size:12.5px}.card .sub b{color:var(--fg);font-weight:600}
.bar,.mini{position:relative;background:#e9edf4;border-radius:99px}
.bar{height:10px;margin:0 0 8px}.mini{height:6px;width:70px;flex:none}
.band{position:absolute;top:0;bottom:0;background:var(--band);border-radius:99px}
.tick{position:absolute;top:-3px;bottom:-3px;width:3px;margin-left:-1.5px;background:var(--acc);border-radius:2px}
.mini .tick{top:-2px;bottom:-2px;width:2px;margin-left:-1px}
.grid{display:grid;grid-template-columns:repeat(auto-fit,minmax(min(560px,100%),1fr));gap:14px}
.panel.wide{grid-column:1/-1}
.panel{background:var(--card);border:1px solid var(--line);border-radius:12px;padding:14px 16px;overflow-x:auto}
table{border-collapse:collapse;width:100%;font-variant-numeric:tabular-nums}
th{font-size:11.5px;text-transform:uppercase;letter-spacing:.5px;color:var(--mut);font-weight:600;text-align:left;padding:4px 8px;border-bottom:1px solid var(--line)}
td{padding:5px 8px;border-bottom:1px solid #f0f2f6;white-space:nowrap}
tr:last-child td{border-bottom:0}
.n{text-align:right}.key{font-weight:500}
tr.link{cursor:pointer}tr.link:hover td{background:#f5f8ff}
.rc{display:flex;align-items:center;gap:7px}.rc .num{font-weight:600;min-width:34px;text-align:right}
.rc .ci{color:var(--mut);font-size:12px}.rate.none{color:var(--mut)}
.share{display:flex;align-items:center;gap:8px}
.hbar{width:110px;height:6px;background:#e9edf4;border-radius:99px;overflow:hidden}
.hbar span{display:block;height:100%;background:var(--bad);opacity:.75}.hbar.t span{background:var(--acc)}
.dot{display:inline-block;width:8px;height:8px;border-radius:50%;margin-right:7px;background:var(--bad)}
.dot.warn{background:var(--warn)}.dot.muted{background:var(--muted)}.dot.ok{background:var(--ok)}
.note,.empty{color:var(--mut);font-size:12.5px;margin:8px 0 0}.fails{color:var(--mut);font-size:12.5px}
.filters{position:sticky;top:0;z-index:5;display:flex;flex-wrap:wrap;align-items:center;gap:10px 16px;background:rgba(244,246,250,.94);backdrop-filter:blur(6px);padding:10px 0;border-bottom:1px solid var(--line)}
.filters label{display:flex;align-items:center;gap:6px;color:var(--mut);font-size:12.5px}
select,input,button{font:inherit;font-size:13px;border:1px solid #cfd6e2;border-radius:7px;padding:5px 8px;background:#fff;color:var(--fg)}
button{cursor:pointer}button:hover{background:#f2f5fb}
.count{margin-left:auto;font-weight:600}
.legend{display:flex;flex-wrap:wrap;gap:6px 18px;color:var(--mut);font-size:12.5px;margin:10px 0 12px}
.legend span{display:flex;align-items:center;gap:6px}
.sw{display:inline-block;width:16px;height:16px;border-radius:4px;background:#fff;border:3px solid #d0d5dd}
.sw.truth{border-color:var(--ok)}.sw.chosen{border-color:#d0d5dd;box-shadow:0 0 0 2px #fff,0 0 0 4px var(--acc)}
.sw.chosen.wrong{box-shadow:0 0 0 2px #fff,0 0 0 4px var(--bad)}.sw.hidden{border-style:dashed}
.eps{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(580px,100%),1fr));gap:14px}
.ep{background:var(--card);border:1px solid var(--line);border-radius:12px;padding:12px 14px;box-shadow:0 1px 2px rgba(16,24,40,.04)}
.ep[hidden]{display:none}
.ep-head{display:flex;align-items:center;gap:10px;flex-wrap:wrap}
.ep-head .id{font-weight:600}.ep .style{color:var(--mut);font-size:12px;margin:-6px 0 10px}
.chip{background:#e8efff;color:#1d4ed8;border-radius:99px;padding:1px 9px;font-size:12px;font-weight:600}
.badge{margin-left:auto;border-radius:99px;padding:2px 10px;font-size:12px;font-weight:600}
.badge.ok,.g.ok{background:var(--okbg);color:#166534}.badge.bad,.g.bad{background:var(--badbg);color:#991b1b}
.badge.warn,.g.warn{background:var(--warnbg);color:#92400e}.badge.muted,.g.muted{background:var(--mutedbg);color:#374151}
.g{border-radius:5px;padding:1px 7px;font-size:12px;font-weight:600}
.cmd{font-size:16px;margin:8px 0 8px;font-weight:500}
.crops{display:flex;flex-wrap:wrap;gap:12px 10px;padding-top:4px}
.crop{position:relative;margin:0;width:100px}
.crop img,.crop .ph{display:block;width:100px;height:100px;border-radius:8px;border:4px solid #d0d5dd;object-fit:cover;background:#f2f4f7}
.crop.truth img,.crop.truth .ph{border-color:var(--ok)}
.crop.chosen img,.crop.chosen .ph{box-shadow:0 0 0 2px #fff,0 0 0 5px var(--acc)}
.crop.chosen.wrong img,.crop.chosen.wrong .ph{box-shadow:0 0 0 2px #fff,0 0 0 5px var(--bad)}
.crop.hidden img,.crop.hidden .ph{border-style:dashed;opacity:.8}
.ph{display:flex!important;align-items:center;justify-content:center;color:#98a2b3;font-size:12px;text-align:center}
.tag{position:absolute;top:-8px;left:50%;transform:translateX(-50%);z-index:2;background:var(--acc);color:#fff;font-size:10.5px;font-weight:700;letter-spacing:.4px;text-transform:uppercase;padding:1px 7px;border-radius:99px}
.crop.wrong .tag{background:var(--bad)}
figcaption{margin-top:5px;font-size:12px;line-height:1.3}
figcaption .nm,figcaption .cls{overflow:hidden;text-overflow:ellipsis;white-space:nowrap}figcaption .nm{font-weight:600}
.cls{color:var(--mut);font-size:12px}
.sc{display:flex;gap:6px;align-items:center;font-variant-numeric:tabular-nums}
.rank{color:var(--mut)}.score{font-weight:600}
.flag{position:absolute;top:74px;left:7px;white-space:nowrap;background:var(--warnbg);color:#92400e;border-radius:4px;padding:0 4px;font-size:10.5px}
.outcome{margin-top:10px;padding-top:9px;border-top:1px solid #f0f2f6;font-size:13px}
.facts{color:var(--mut)}.detail{color:#475467;font-size:12.5px;margin-top:4px;white-space:pre-wrap}
.run details{background:var(--card);border:1px solid var(--line);border-radius:10px;padding:8px 14px;margin-bottom:10px}
.run summary{cursor:pointer;font-weight:600}
pre{font-size:12px;overflow:auto;max-height:420px;margin:8px 0 0}
footer{color:var(--mut);font-size:12px;padding:24px 24px 40px}
"#;

/// The page's script: the episode filters.
pub(super) const JS: &str = r#"
(function(){
  var eps=[].slice.call(document.querySelectorAll('.ep'));
  var sels=[].slice.call(document.querySelectorAll('.filters select'));
  var text=document.getElementById('f-text'),count=document.getElementById('count');
  var none=document.getElementById('none');
  function apply(){
    var q=text.value.trim().toLowerCase(),n=0;
    eps.forEach(function(e){
      var ok=sels.every(function(s){return !s.value||e.getAttribute('data-'+s.getAttribute('data-key'))===s.value;})
        &&(!q||e.getAttribute('data-text').indexOf(q)>=0);
      e.hidden=!ok;if(ok)n++;
    });
    count.textContent=n+' of '+eps.length+' episodes shown';
    none.hidden=n>0||eps.length===0;
  }
  sels.forEach(function(s){s.addEventListener('change',apply);});
  text.addEventListener('input',apply);
  document.getElementById('f-reset').addEventListener('click',function(){
    sels.forEach(function(s){s.value='';});text.value='';apply();
  });
  [].slice.call(document.querySelectorAll('tr.link')).forEach(function(tr){
    tr.addEventListener('click',function(){
      var s=document.getElementById('f-'+tr.getAttribute('data-set'));
      if(!s)return;s.value=tr.getAttribute('data-value');apply();
      document.getElementById('episodes').scrollIntoView({behavior:'smooth'});
    });
  });
  apply();
})();
"#;
